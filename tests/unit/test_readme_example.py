"""The README's plugin example is real code: extract it, run it, check it against J^T (k F)."""

import re
from pathlib import Path

import numpy as np

from exoframe.kinds.feedback import FeedbackContext, FeedbackInput, FeedbackOutput, FeedbackStrategy

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_feedback_example_runs_and_is_correct():
    text = README.read_text()
    block = re.search(r"```python\n(# my_lab_feedback.*?)```", text, re.S).group(1)
    ns: dict = {}
    exec(compile(block, "README.md", "exec"), ns)
    cls = ns["ScaledReflection"]
    assert issubclass(cls, FeedbackStrategy)
    cfg = cls.Config(k=0.3)
    strat = cls(cfg, FeedbackContext(dt_s=0.002))
    rng = np.random.default_rng(0)
    inp, out = FeedbackInput(), FeedbackOutput()
    inp.jac_p[:] = rng.normal(size=(3, 7))
    inp.f_ref_n[:] = [1.0, -2.0, 0.5]
    inp.q_d0_rad[:] = rng.normal(size=7)
    strat.compute(inp, out)
    expected = sum(0.3 * inp.f_ref_n[r] * inp.jac_p[r] for r in range(3))  # J^T F written out by rows
    assert np.allclose(out.tau_ff_nm, expected)
    assert np.array_equal(out.q_d_rad, inp.q_d0_rad)
    inp.feedback_ok = False
    strat.compute(inp, out)
    assert not out.tau_ff_nm.any()


def test_readme_pandas_line_loads_a_short_runs_trace(tmp_path):
    """The README's ``pandas.read_csv(...)`` line, run as written on the trace of a short demo run."""
    import pandas

    from exoframe.cli.main import main

    line = re.search(r'`(pandas\.read_csv\("runs/demo/trace\.csv"\))`', README.read_text()).group(1)
    out = tmp_path / "runs" / "demo"
    root = README.parent
    assert main(["run", "--profile", str(root / "profiles/demo.toml"), "--duration", "0.2", "--out", str(out),
                 "--quiet"]) == 0
    trace = eval(line.replace("runs/demo", str(out)), {"pandas": pandas})
    assert len(trace) == 100  # 0.2 s at the demo's 500 Hz
    assert {"t_s", "alpha", "ik_reached", "engaged", "fault"} <= set(trace.columns)
    assert trace["t_s"].is_monotonic_increasing
