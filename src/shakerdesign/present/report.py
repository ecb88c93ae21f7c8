"""A one-page report of a design run: what a test engineer files with the test.

:func:`write_report` turns a run's summary (the dict ``summary.json`` holds) and its figures into
one self-contained ``report.html``: the model (floors, natural frequencies, where the matrices
came from), the exciter, the load with the scale actually played, the rig's limits with the
margin to each, the errors per floor (e_t, Eq. 3.8; e_f, Eq. 3.9; the normalised RMS error of
Eq. 3.23 and the plain relative RMS error), the actuator's peaks and the figures, embedded as
base64 PNG. The page links to nothing outside itself, so it can be mailed or archived as is.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Iterable
from pathlib import Path

from shakerdesign.core.errors import InputError
from shakerdesign.core.units import format_band, format_number, format_quantity
from shakerdesign.export.atomic import write_text_atomic
from shakerdesign.present.verdict import limit_label

# Suffixes of the summary's keys and the unit they mean (peak_m, max_accel_m_s2, ...).
_KEY_UNITS = (
    ("_m_s2", "m/s^2"), ("_N_s", "N/s"), ("_m_s", "m/s"), ("_rad_s", "rad/s"), ("_hz", "Hz"),
    ("_kg", "kg"), ("_N", "N"), ("_m", "m"), ("_s", "s"), ("_V", "V"), ("_g", "g"),
)

_CSS = """
body{font-family:system-ui,Helvetica,Arial,sans-serif;margin:24px auto;max-width:1100px;
color:#222;font-size:14px}
h1{font-size:22px;margin-bottom:2px}h2{font-size:17px;border-bottom:1px solid #ccc;
margin-top:22px;padding-bottom:2px}
.sub{color:#555;margin-top:0}
table{border-collapse:collapse;margin:6px 0}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f0f0f0}td.l,th.l{text-align:left}
tr.target td{background:#fff6d6;font-weight:600}
.ok{color:#17692e;font-weight:600}.bad{color:#b00020;font-weight:600}
.grid{display:grid;grid-template-columns:1fr 1fr;gap:0 28px}
figure{margin:10px 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{color:#555;font-size:12px}
"""


def unit_of_key(key: str) -> str:
    """The unit a summary key names by its suffix (``stroke_peak_m`` -> ``m``), or ``""``."""
    for suffix, unit in _KEY_UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def _q(value, unit: str = "", digits: int = 3) -> str:
    if isinstance(value, bool) or value is None:
        return html.escape(str(value if value is not None else "n/a"))
    if isinstance(value, (int, float)):
        return html.escape(format_quantity(float(value), unit, digits) if unit
                           else format_number(float(value), digits))
    return html.escape(str(value))


def _table(header: Iterable[str], rows: Iterable[Iterable[str]], *, left: int = 1,
           row_class: Iterable[str] | None = None) -> str:
    """An HTML table; cells are already escaped; the first ``left`` columns align left."""
    head = "".join(f'<th class="l">{h}</th>' if i < left else f"<th>{h}</th>"
                   for i, h in enumerate(header))
    classes = list(row_class) if row_class is not None else None
    body = []
    for k, row in enumerate(rows):
        cells = "".join(f'<td class="l">{c}</td>' if i < left else f"<td>{c}</td>"
                        for i, c in enumerate(row))
        cls = f' class="{classes[k]}"' if classes and classes[k] else ""
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _pairs(rows: list[tuple[str, str]]) -> str:
    """A two-column table of (label, escaped value) rows."""
    cells = "".join(f'<tr><th class="l">{html.escape(k)}</th><td class="l">{v}</td></tr>'
                    for k, v in rows)
    return f"<table>{cells}</table>"


def _model_section(s: dict) -> str:
    model = s.get("model") or {}
    freqs = model.get("natural_freq_hz") or []
    src = model.get("source") or {}
    rows = [("name", _q(model.get("name") or "(unnamed)")),
            ("floors (DOFs)", _q(model.get("n_dofs"))),
            ("natural frequencies", html.escape(", ".join(format_number(f, 4) for f in freqs))
             + (" Hz" if freqs else ""))]
    for key in ("mass", "stiffness", "damping", "file"):
        if src.get(key):
            rows.append((f"{key} from", _q(src[key])))
    return "<h2>Model</h2>" + _pairs(rows)


def _exciter_section(s: dict) -> str:
    exc = s.get("exciter") or {}
    rows = [(k, _q(v, unit_of_key(k))) for k, v in exc.items() if not isinstance(v, (dict, list))]
    targets = s.get("target") or []
    if targets:
        rows.append(("target", html.escape(", ".join(
            f"floor {t.get('floor')} {t.get('quantity')} ({_frame(t.get('quantity'))})"
            + (f" (weight {format_number(t['weight'])})" if t.get("weight") not in (None, 1.0)
               else "") for t in targets))))
    return "<h2>Exciter</h2>" + _pairs(rows)


def _load_scale(load: dict, s: dict) -> tuple[float | None, str]:
    """The factor the record was scaled by to fit the rig, and a sentence saying so."""
    scale = s.get("scale")
    if scale is None or s.get("rig_policy") != "scaled":
        return None, "as given (not scaled to fit the rig)"
    return float(scale), f"scaled by {format_number(float(scale), 4)} to fit the rig"


def _load_section(s: dict) -> str:
    load = s.get("load") or {}
    rows = [("kind", _q(load.get("kind"))), ("name", _q(load.get("name")))]
    for key in ("fs_hz", "duration_s", "n_samples", "pga_m_s2", "pga_g", "rms_m_s2"):
        if key in load:
            rows.append((key.rsplit("_", 2)[0] if key != "n_samples" else "samples",
                         _q(load[key], unit_of_key(key) if key != "n_samples" else "")))
    if "floors" in load and load.get("floors"):
        rows.append(("floors loaded", _q(", ".join(str(f) for f in load["floors"]))))
    _, sentence = _load_scale(load, s)
    rows.append(("scale played", html.escape(sentence)))
    src = load.get("source") or {}
    if src.get("file"):
        rows.append(("record from", _q(src["file"])))
    if src.get("generator"):
        rows.append(("generator", _q(f"{src['generator']} (seed {src.get('seed')})")))
    return "<h2>Load</h2>" + _pairs(rows)


def _margin_rows(s: dict) -> list[list[str]]:
    """One row per limit the run was checked against (LimitCheck.to_dict of each)."""
    rows = []
    for c in s.get("limit_checks") or []:
        if c.get("limit") in ("finite", "unit", "channel"):
            continue
        unit = c.get("unit", "")
        excess = c.get("excess")
        margin = None if excess is None or not math.isfinite(excess) else -excess
        allowed = c.get("allowed")
        if isinstance(allowed, list):
            allowed_text = _q(" .. ".join(format_number(v) for v in allowed))
            used = None
        else:
            allowed_text = _q(allowed, unit)
            value = c.get("value")
            used = (100 * abs(value) / allowed if isinstance(allowed, (int, float)) and allowed
                    and isinstance(value, (int, float)) else None)
        when = c.get("time_s")
        rows.append([_q(f"{limit_label(str(c.get('limit')))} ({c.get('channel') or 'command'})"),
                     _q(c.get("value"), unit), allowed_text, _q(margin, unit),
                     "" if used is None else _q(used, digits=4) + " %",
                     "" if when is None else _q(when, "s"),
                     '<span class="ok">ok</span>' if c.get("passed")
                     else '<span class="bad">VIOLATED</span>'])
    return rows


def _actuator_unit(key: str, command_unit: str) -> str:
    """Unit of an actuator summary key; ``command_*`` keys are in the command's unit."""
    if key.startswith("command_"):
        return f"{command_unit}/s" if key.endswith("_per_s") else command_unit
    return unit_of_key(key)


def _rig_section(s: dict) -> str:
    rig = s.get("rig") or {}
    out = "<h2>Rig and the margin to each limit</h2>"
    if rig:
        out += _pairs([(k, _q(v, unit_of_key(k))) for k, v in rig.items()
                       if not isinstance(v, (dict, list))])
    rows = _margin_rows(s)
    if rows:
        out += _table(["limit", "peak", "allowed", "margin", "used", "when", "status"], rows)
    else:
        out += "<p>No rig limits were given for this run: nothing was checked.</p>"
    act = s.get("actuator") or {}
    peaks = [(k, v) for k, v in act.items() if isinstance(v, (int, float))
             and not isinstance(v, bool) and ("peak" in k or "rms" in k)]
    if peaks:
        unit = act.get("command_unit", "")
        out += "<h3>Actuator (predicted)</h3>" + _table(
            ["quantity", "value"],
            [[_q(k), _q(v, _actuator_unit(k, unit))] for k, v in peaks])
    return out


def _scalars_section(title: str, d, skip=()) -> str:
    """A section of the scalar entries of ``d`` (lists of numbers joined), or nothing."""
    if not isinstance(d, dict) or not d:
        return ""
    rows = []
    for k, v in d.items():
        if k in skip or isinstance(v, dict):
            continue
        if isinstance(v, list):
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
                continue
            text = html.escape(", ".join(format_number(x, 4) for x in v))
            unit = unit_of_key(k)
            rows.append((k, text + (f" {unit}" if unit else "")))
        else:
            rows.append((k, _q(v, unit_of_key(k))))
    return f"<h3>{html.escape(title)}</h3>" + _pairs(rows) if rows else ""


def _errors_section(s: dict) -> str:
    errors = s.get("errors") or []
    targets = {(t.get("floor"), t.get("quantity")) for t in s.get("target") or []}
    rows, classes = [], []
    for r in errors:
        frame = _frame(r.get("quantity"))
        rows.append([_q(r.get("floor")), _q(f"{r.get('quantity')} ({frame})" if frame
                                            else r.get("quantity")), _q(r.get("e_t")),
                     _q(r.get("e_f")), _q(r.get("rel_rms")), _q(r.get("nrms_eq323"))])
        classes.append("target" if (r.get("floor"), r.get("quantity")) in targets else "")
    bands = s.get("bandstop_rad_s") or []
    band_text = ", ".join(format_band(a / (2 * math.pi), b / (2 * math.pi)) for a, b in bands)
    head = ("<h2>Errors per floor</h2><p>Against the response to the full, unfiltered load; "
            "target rows highlighted. e_t: Eq. 3.8, e_f: Eq. 3.9, nRMS: Eq. 3.23 (compares sums "
            "of |y|, not the error), rel RMS: RMS of the difference over RMS of the target. "
            f"Band-stop: {html.escape(band_text or 'none')}.</p>")
    return head + _table(["floor", "quantity", "e_t", "e_f", "rel RMS", "nRMS (3.23)"], rows,
                         left=2, row_class=classes)


#: Refinement keys a reader of the verdict needs; the rest are the solver's internals
#: (``end_u_first``, ``band_above_knots``, ``reused_factorisation``...), in the appendix.
_REFINEMENT_HEADLINE = ("method", "status", "solver", "iterations", "solve_time_s",
                        "tracking_error")
_NO_SHARE = ("finite", "unit", "channel", "range", "ramp_in", "ramp_out", "fs", "duration")


def _frame(quantity) -> str:
    from shakerdesign.model.plant import QUANTITY_REFERENCE

    return QUANTITY_REFERENCE.get(str(quantity), "")


def _verdict_rows(s: dict) -> list[tuple[str, str]]:
    """The headline: within the rig, the target's error, the other floors, the pre-roll."""
    rows = []
    checks = [c for c in s.get("limit_checks") or [] if isinstance(c, dict)]
    if not s.get("rig"):
        rows.append(("rig", '<span class="bad">no rig profile: nothing was checked</span>'))
    else:
        name = html.escape(str((s.get("rig") or {}).get("name") or "the job's [rig]"))
        failed = [c.get("limit") for c in checks if not c.get("passed")]
        shares = [(abs(c["value"]) / c["allowed"], c.get("limit")) for c in checks
                  if c.get("limit") not in _NO_SHARE and isinstance(c.get("value"), (int, float))
                  and isinstance(c.get("allowed"), (int, float)) and c.get("allowed")]
        if failed:
            text = (f'<span class="bad">OUTSIDE the rig {name}</span>: '
                    f"{html.escape(', '.join(map(str, failed)))} broken")
        else:
            text = f'<span class="ok">within the rig {name}</span>'
            if shares:
                share, limit = max(shares)
                text += (f": largest use {100 * share:.1f} % of the "
                         f"{html.escape(limit_label(str(limit)))} limit")
        rows.append(("rig", text))
    targets = [(t.get("floor"), t.get("quantity")) for t in s.get("target") or []]
    errors = [r for r in s.get("errors") or [] if isinstance(r, dict)]
    by_key = {(r.get("floor"), r.get("quantity")): r for r in errors}
    target_errs = [by_key[t]["rel_rms"] for t in targets if t in by_key
                   and isinstance(by_key[t].get("rel_rms"), (int, float))]
    for floor, quantity in targets:
        r = by_key.get((floor, quantity), {})
        rows.append((f"target {floor}:{quantity} ({_frame(quantity)})",
                     f"rel RMS {_q(r.get('rel_rms'))}, e_t {_q(r.get('e_t'))}, "
                     f"e_f {_q(r.get('e_f'))}"))
    if targets and target_errs:
        quantity = targets[0][1]
        worst = max(target_errs)
        others = [r for r in errors if r.get("quantity") == quantity
                  and (r.get("floor"), quantity) not in targets
                  and isinstance(r.get("rel_rms"), (int, float))]
        if others:
            off = sorted(r["floor"] for r in others if r["rel_rms"] > worst)
            errs = [r["rel_rms"] for r in others]
            text = f"rel RMS {_q(min(errs))} to {_q(max(errs))}"
            if off:
                text += (f': <span class="bad">floor{"s" if len(off) > 1 else ""} '
                         f"{html.escape(', '.join(map(str, off)))} not reproduced</span> "
                         "(off by more than the target's error: one exciter reproduces one "
                         "floor)")
            else:
                text += ": every floor within the target's error"
            rows.append((f"other floors ({_frame(quantity)} {quantity})", text))
    pre = s.get("preroll_s")
    text = f"{_q(pre, 's')} before t = 0" if pre is not None else "none"
    peaks = s.get("preroll_motion")
    if isinstance(peaks, dict):
        from shakerdesign.present.verdict import preroll_text

        try:
            text += ": " + html.escape(preroll_text(peaks))
        except (KeyError, TypeError, ValueError):
            pass  # a summary from another version: the duration alone
    rows.append(("pre-roll motion", text + " (shaded on every time axis of the figures)"))
    return rows


def _command_file_rows(folder: Path | None) -> list[tuple[str, str]]:
    """The command file the rig plays: its name, SHA-256 and the date it was written."""
    import datetime

    from shakerdesign.export.folders import file_sha256

    if folder is None:
        return []
    for stem in ("command_voltage", "command"):
        for suffix in (".drv", ".csv", ".h5", ".mat", ".txt"):
            path = folder / f"{stem}{suffix}"
            if path.is_file():
                when = datetime.datetime.fromtimestamp(path.stat().st_mtime, datetime.UTC)
                return [("command file", _q(path.name)),
                        ("SHA-256 of the file", f"<code>{file_sha256(path)}</code>"),
                        ("written", _q(when.strftime("%Y-%m-%d %H:%M UTC")))]
    return []


def _verdict_section(s: dict, folder: Path | None) -> str:
    files = _command_file_rows(folder)
    return "<h2>Verdict</h2>" + _pairs(_verdict_rows(s)) + (_pairs(files) if files else "")


def _headline_of(refinement):
    if not isinstance(refinement, dict):
        return refinement
    return {k: refinement[k] for k in _REFINEMENT_HEADLINE if k in refinement}


def _figure_html(path: Path) -> str:
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read the figure ({exc.strerror or exc})") from None
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        raise InputError(f"{path}: not a PNG image; the report embeds PNG figures only")
    b64 = base64.b64encode(data).decode("ascii")
    name = html.escape(Path(path).name)
    return (f'<figure><img alt="{name}" src="data:image/png;base64,{b64}">'
            f"<figcaption>{name}</figcaption></figure>")


def report_html(summary: dict, figures: Iterable[Path] = (), *, title: str | None = None,
                folder: Path | None = None) -> str:
    """The report as one HTML string (see :func:`write_report`); ``folder``: the run folder
    whose command file the verdict names."""
    if not isinstance(summary, dict):
        raise InputError(f"report: expected the run's summary as a dict, got "
                         f"{type(summary).__name__}")
    name = title or summary.get("name") or "shakerdesign run"
    sw = summary.get("software") or {}
    exc = summary.get("exciter") or {}
    load = summary.get("load") or {}
    subtitle = (f"{str(exc.get('type', '')).upper()} on floor {exc.get('floor', '?')}, "
                f"{load.get('kind', '')} load {load.get('name', '')}; "
                f"{sw.get('name', 'shakerdesign')} {sw.get('version', '')}")
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(str(name))}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(str(name))}</h1><p class=\"sub\">{html.escape(subtitle)}</p>",
        _verdict_section(summary, folder),
        '<div class="grid"><div>', _model_section(summary), _exciter_section(summary),
        "</div><div>", _load_section(summary), "</div></div>",
        _rig_section(summary),
        _scalars_section("Actuator compensation (voltage command)", summary.get("voltage")),
        _scalars_section("Refinement (constrained QP)", _headline_of(summary.get("refinement"))),
        _errors_section(summary),
    ]
    figs = [_figure_html(Path(p)) for p in figures]
    if figs:
        parts += ["<h2>Figures</h2>", *figs]
    internals = _scalars_section("Appendix: the solver's internals", summary.get("refinement"),
                                 skip=("attempts", *_REFINEMENT_HEADLINE))
    if internals:
        parts.append(internals.replace("<h3>", "<h2>").replace("</h3>", "</h2>"))
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


#: Figures of a run folder in the order a reader wants them; other PNGs follow by name.
FIGURE_ORDER = ("transfer_function.png", "command.png", "floors.png", "floors_displacement.png",
                "errors.png")


def report_for_folder(folder, out_path=None, *, title: str | None = None) -> Path:
    """Write ``report.html`` for a run folder from its ``summary.json`` and PNG figures.

    Figures come in :data:`FIGURE_ORDER`, then any other PNG by name. ``out_path`` defaults to
    ``folder/report.html``. InputError when the folder has no readable ``summary.json``.
    """
    import json

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder; expected a run folder with summary.json")
    summary_path = folder / "summary.json"

    def _no_constant(name):  # summaries are written without NaN/Infinity: one is an edit
        raise InputError(f"{summary_path}: holds {name}; a run's summary is finite (was it "
                         "edited? run the design again)")

    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"),
                             parse_constant=_no_constant)
    except FileNotFoundError:
        raise InputError(f"{summary_path}: not found; expected the folder a design run "
                         "wrote") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{summary_path}: not a readable summary ({exc})") from None
    if not isinstance(summary, dict):
        raise InputError(f"{summary_path}: a JSON {type(summary).__name__}; expected a design "
                         "run's summary (an object)")
    missing = [k for k in ("exciter", "errors") if k not in summary]
    if missing:
        raise InputError(f"{summary_path}: not a design run's summary (no "
                         f"{', '.join(missing)}); expected the folder a design run wrote")
    check_summary_types(summary, str(summary_path))
    pngs = sorted(folder.glob("*.png"))
    ordered = [folder / n for n in FIGURE_ORDER if (folder / n) in pngs]
    ordered += [p for p in pngs if p not in ordered]
    out = Path(out_path) if out_path is not None else folder / "report.html"
    if title is None and not isinstance(summary.get("name"), str):
        title = _job_name(folder / "job.toml")
    try:
        return write_report(summary, ordered, out, title=title)
    except InputError:
        raise  # the writer's own refusal (a missing folder, a file there) names its cause
    except (TypeError, AttributeError, KeyError, ValueError, IndexError) as exc:
        # a field the checks above do not know, of another type than a run writes
        raise InputError(f"{summary_path}: a field has another type than a design run writes "
                         f"({type(exc).__name__}: {exc}); was it edited? run the design "
                         "again") from None


#: The summary's tables and lists of rows, as a design run writes them.
_DICT_FIELDS = ("software", "model", "exciter", "load", "band_limit", "actuator", "rig",
                "timing_s", "refinement", "voltage", "rig_policy_detail")
_ROW_FIELDS = ("errors", "errors_band", "limit_checks", "target")
_LIST_FIELDS = ("notes", "envelope_s", "bandstop_rad_s")
_ROW_TYPES = {"floor": (int,), "quantity": (str,), "e_t": (int, float), "e_f": (int, float),
              "nrms_eq323": (int, float), "rel_rms": (int, float), "weight": (int, float),
              "limit": (str,), "unit": (str,), "channel": (str,), "detail": (str,),
              "excess": (int, float), "passed": (bool,)}


def _typename(value) -> str:
    return "null" if value is None else type(value).__name__


def check_summary_types(summary: dict, where: str) -> None:
    """InputError naming the first field of ``summary`` whose type is not the one a design
    run writes (a table, a list of rows, a row's floor, quantity or number).

    Examples
    --------
    >>> check_summary_types({"exciter": {}, "errors": []}, "summary.json")
    >>> check_summary_types({"exciter": 5, "errors": []}, "summary.json")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shakerdesign.core.errors.InputError: summary.json: exciter is a int; a design run writes ...
    """
    def bad(field: str, value, expected: str):
        raise InputError(f"{where}: {field} is a {_typename(value)}; a design run writes "
                         f"{expected}")

    for key in _DICT_FIELDS:
        if key in summary and summary[key] is not None and not isinstance(summary[key], dict):
            bad(key, summary[key], "a table (object)")
    for key in _LIST_FIELDS:
        if key in summary and summary[key] is not None and not isinstance(summary[key], list):
            bad(key, summary[key], "a list")
    if "name" in summary and summary["name"] is not None and not isinstance(summary["name"],
                                                                            str):
        bad("name", summary["name"], "a string")
    for key in _ROW_FIELDS:
        rows = summary.get(key)
        if rows is None:
            continue
        if not isinstance(rows, list):
            bad(key, rows, "a list of rows")
        for i, row in enumerate(rows):
            if not isinstance(row, dict):
                bad(f"{key}[{i}]", row, "a row (object)")
            for field, types in _ROW_TYPES.items():
                value = row.get(field)
                if value is None:
                    continue
                if not isinstance(value, types) or (bool not in types
                                                    and isinstance(value, bool)):
                    bad(f"{key}[{i}].{field}", value,
                        " or ".join("a number" if t in (int, float) else f"a {t.__name__}"
                                    for t in dict.fromkeys(
                                        float if t is int else t for t in types)))


def _job_name(job_path: Path) -> str | None:
    """The ``name`` of the job a run folder keeps beside its results, if it has one."""
    import tomllib

    try:
        with open(job_path, "rb") as fh:
            name = tomllib.load(fh).get("name")
    except (OSError, tomllib.TOMLDecodeError):
        return None
    return str(name) if name else None


def write_report(summary: dict, figures: Iterable[Path], out_path, *, force: bool = True,
                 title: str | None = None) -> Path:
    """Write a self-contained one-page ``report.html`` of a design run (atomically).

    Parameters
    ----------
    summary : dict
        The run's summary (what ``summary.json`` holds: model, exciter, load, target, errors,
        actuator, limits_check, rig_range_fit, ...); missing sections are left out.
    figures : iterable of path
        PNG files to embed (base64), in order.
    out_path : path
        The HTML file to write.
    force : bool
        Replace an existing file (a report belongs to the run that writes it).
    title : str, optional
        Heading; default the summary's ``name``.

    Returns
    -------
    Path
        ``out_path``.
    """
    text = report_html(summary, list(figures), title=title, folder=Path(out_path).parent)
    return write_text_atomic(Path(out_path), text, force=force)
