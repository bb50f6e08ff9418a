"""The conditioning study (dwmr/studies/conditioning.py): each configuration is the paper run with
the one change it names, and its table is the CSV's numbers."""
import numpy as np

from dwmr.runs.spec import RunSpec
from dwmr.studies import conditioning as conditioning_study


def test_the_default_configuration_is_dwmr_run_paper_and_each_other_changes_one_part():
    study = conditioning_study
    specs = {labels["configuration"]: spec for labels, spec in study.grid()}
    assert specs["default"] == RunSpec()  # the same runs as `dwmr run paper`'s ensemble
    for name, spec in specs.items():
        changed = {k for k, v in spec.as_config().items() if v != RunSpec().as_config()[k]}
        assert len(changed) == (0 if name == "default" else 1), (name, changed)


def test_the_table_is_median_min_max_and_spread_of_the_rows():
    study = conditioning_study
    errors = [0.0085, 0.0081, 0.0107, 0.0083, 0.0086]
    rows = [{"configuration": "default", "max_position_error_true": e, "switches": 2, "failure": "", "versions": ""}
            for e in errors]
    rows += [{"configuration": "law w~ only", "max_position_error_true": None, "switches": "", "failure": "sample 3",
              "versions": ""}]
    md = study.markdown(rows)
    med, lo, hi = 1000 * np.median(errors), 1000 * min(errors), 1000 * max(errors)
    assert (f"| default | nothing: the model as shipped | 5 | {med:.4g} | {lo:.4g} | {hi:.4g} | "
            f"{100 * (hi - lo) / med:.3g} % | 2 |") in md
    assert "| law w~ only |" in md and "| 1 | failed |" in md
    assert "| idealised friction |" not in md  # a configuration without runs is left out
