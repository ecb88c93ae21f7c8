"""The five-story test tower of the thesis (§3.2), the embedded default of ``shakerdesign demo``.

M5, C5, K5 of Eqs. 3.26–3.28 live in the repository's ``data/tower5/`` (transcribed, with the
K[0,1] sign typo fixed: see its SOURCE.md), and the HMD's rig profile in ``data/rigs/``; both
ship inside the package (``shakerdesign/data``) and are read with :mod:`importlib.resources`,
so an installed wheel works from any folder. The HMD of 1.5 t sits on the 5th floor (§3.2.5).
"""

from __future__ import annotations

from importlib import resources

from shakerdesign.model.building import BuildingModel, read_model

HMD_MASS_KG = 1500.0
HMD_FLOOR = 5
FS_HZ = 100.0


def _data(*parts: str):
    return resources.files("shakerdesign").joinpath("data", *parts)


def tower5_model() -> BuildingModel:
    """The updated tower model (kg, N/m, N*s/m inside) from Eqs. 3.26–3.28.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> tower = sd.tower5_model()
    >>> tower.dofs, round(float(tower.M.trace()))                  # floors, total mass in kg
    ([1, 2, 3, 4, 5], 96828)
    >>> [round(float(f), 3) for f in sd.modal_analysis(tower).natural_freq_hz]   # Hz
    [0.525, 1.758, 2.95, 3.67, 5.38]
    """
    with resources.as_file(_data("tower5")) as folder:
        return read_model(str(folder / "M5.txt"), str(folder / "K5.txt"),
                          str(folder / "C5.txt"), mass_unit="kg", stiffness_unit="kN/m",
                          damping_unit="kN*s/m", name="tower5 (thesis Eqs. 3.26-3.28)")


def hmd_rig():
    """The tower HMD's rig profile (stroke 0.4 m, acceleration 3 m/s^2, ...) as a
    :class:`~shakerdesign.export.rig.RigProfile`, read from the shipped ``tower5-hmd.toml``.

    Examples
    --------
    >>> rig = hmd_rig()
    >>> rig.name, rig.unit
    ('tower5-hmd', 'm/s^2')
    """
    import tomllib

    from shakerdesign.export.rig import rig_from_dict

    table = tomllib.loads(_data("rigs", "tower5-hmd.toml").read_text())
    return rig_from_dict(table, "tower5-hmd (shipped)")
