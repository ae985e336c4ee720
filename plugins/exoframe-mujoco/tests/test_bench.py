"""The ``mujoco`` entry of ``exoframe bench`` through its hook: MuJoCo's step and the slave's tick per mode."""

from exoframe_mujoco.hooks import exoframe_benchmarks


def test_the_bench_entry_reports_mujocos_step_and_each_mode():
    (label, run), = exoframe_benchmarks()
    assert label == "mujoco"
    out = run(20)
    assert set(out) == {"position", "impedance"}
    for mode in out.values():
        assert mode["tick"]["n"] == mode["mj_step"]["n"] == 20
        # a tick is `substeps` MuJoCo steps plus the control law and the read: more than one bare step
        assert mode["tick"]["p50_us"] > mode["mj_step"]["p50_us"] > 0
    imp = out["impedance"]
    assert 0 < imp["impedance_law"]["p50_us"] < imp["torque_compute"]["p50_us"]
