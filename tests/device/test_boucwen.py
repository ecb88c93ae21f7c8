"""The simple Bouc–Wen model of ch. 4 (Eqs. 4.10–4.16) and its refit (§4.3.2)."""

import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.device.boucwen import EQ_4_13, BoucWen, at_current
from shakerdesign.hybrid.specimen import BoucWen as HybridBoucWen


def test_one_model_hybrid_specimen_is_the_device_model():
    assert issubclass(HybridBoucWen, BoucWen)
    assert HybridBoucWen.eq_4_13().alpha_N_m == EQ_4_13["alpha_N_m"]


def test_current_laws_scale_eq_4_13_and_refuse_outside_the_range():
    assert at_current(0.0).c_Ns_m == pytest.approx(EQ_4_13["c_Ns_m"])
    assert at_current(3.0).c_Ns_m > 3 * EQ_4_13["c_Ns_m"]
    with pytest.raises(InputError, match="calibrated range"):
        at_current(3.2)


@pytest.mark.slow
def test_refit_from_a_noisy_record_within_5_pct():
    from shakerdesign.hybrid.device_studies import bouc_wen_refit

    fit, clean_nrms, _ = bouc_wen_refit(noise_pct=0.2)
    assert max(fit.parameter_error_pct.values()) < 5.0
    assert fit.nrms_pct <= 2.0 and clean_nrms <= 2.0
