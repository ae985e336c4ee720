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
