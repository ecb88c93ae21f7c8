"""`shakerdesign report` through the real main(): a summary that is not a run's is one line."""

import json

import pytest

from tests.cli.refusals import one_line_exit_2, run_cli


@pytest.mark.parametrize("field, value, expect", [
    ("exciter", 5, "exciter is a int"),
    ("errors", "x", "errors is a str"),
    ("errors", [7], r"errors[0] is a int"),
    ("errors", [{"floor": [5], "quantity": "acceleration"}], "errors[0].floor is a list"),
    ("limit_checks", [{"limit": "stroke", "excess": "big"}], "limit_checks[0].excess is a str"),
])
def test_a_wrong_typed_summary_field_is_named_not_a_traceback(main, tmp_path, capsys, field,
                                                              value, expect):
    summary = {"exciter": {"type": "hmd"}, "errors": [], field: value}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    rc = main(["report", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and expect in err, err
    assert not (tmp_path / "report.html").exists()


@pytest.mark.parametrize("text, expect", [
    ("[]", "a JSON list"),                      # a traceback before
    ("{}", "no exciter, errors"),               # an empty report, exit 0
    ('{"exciter": {}, "errors": [{"rel_rms": NaN}]}', "holds NaN"),  # 'nan' in the page
])
def test_report_refuses_what_is_not_a_run_summary(tmp_path, capsys, text, expect):
    (tmp_path / "summary.json").write_text(text)
    rc, err = run_cli(capsys, ["report", tmp_path])
    one_line_exit_2(rc, err)
    assert expect in err and not (tmp_path / "report.html").exists()
