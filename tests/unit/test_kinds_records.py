"""The plugin-facing records own their arrays: read-only properties a plugin fills in place and cannot rebind
(the error names the field and says how to write it); buffers handed to a constructor are checked and shared;
the scalars stay writable. The master station's one aliasing (sample = state = feedback input) is what its
comment says, and the stations are built from their parts."""

import dataclasses

import numpy as np
import pytest

from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput
from exoframe.kinds.mapping import MappingResult
from exoframe.kinds.master import MasterState
from exoframe.kinds.slave import SlaveState

# (record, how the error message calls it, array fields with their shapes and initial values, scalars)
RECORDS = {
    "MasterState": (lambda: MasterState(), "state",
                    {"q_rad": ((7,), 0.0), "dq_rad_s": ((7,), 0.0), "tau_measured_nm": ((7,), np.nan),
                     "passive": ((6,), 0.0), "arm_lengths_m": ((2,), np.nan)},
                    {"estop": True, "fault_code": 3}),
    "SlaveState": (lambda: SlaveState(5), "state",
                   {"q_rad": ((5,), 0.0), "dq_rad_s": ((5,), 0.0), "ee_pos_m": ((3,), 0.0),
                    "ee_quat_xyzw": ((4,), [0.0, 0.0, 0.0, 1.0]), "wrench_n": ((6,), np.nan)},
                   {"fault_code": 2}),
    "MappingResult": (lambda: MappingResult(5), "out",
                      {"q_rad": ((5,), 0.0), "dq_rad_s": ((5,), 0.0), "target_pos_m": ((3,), 0.0),
                       "target_quat_xyzw": ((4,), [0.0, 0.0, 0.0, 1.0])},
                      {"reached": False, "residual_m": 0.1, "residual_rad": 0.2, "solve_us": 3.0}),
    "FeedbackInput": (lambda: FeedbackInput(), "inp",
                      {"q_h_rad": ((7,), 0.0), "dq_h_rad_s": ((7,), 0.0), "q_d0_rad": ((7,), 0.0),
                       "dq_d0_rad_s": ((7,), 0.0), "jac_p": ((3, 7), 0.0), "p_act_m": ((3,), 0.0),
                       "dp_act_m_s": ((3,), 0.0), "p_0_m": ((3,), 0.0), "dp_0_m_s": ((3,), 0.0),
                       "f_ref_n": ((3,), 0.0)},
                      {"feedback_ok": False}),
    "FeedbackOutput": (lambda: FeedbackOutput(), "out",
                       {"q_d_rad": ((7,), 0.0), "dq_d_rad_s": ((7,), 0.0), "tau_ff_nm": ((7,), 0.0)},
                       {"alpha": 0.5}),
}
FIELDS = [(name, field) for name, (_, _, arrays, _) in RECORDS.items() for field in arrays]


@pytest.mark.parametrize("name,field", FIELDS)
def test_an_array_field_is_owned_float64_and_cannot_be_rebound(name, field):
    make, holder, arrays, _ = RECORDS[name]
    rec = make()
    shape, initial = arrays[field]
    a = getattr(rec, field)
    assert isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape
    np.testing.assert_array_equal(a, np.broadcast_to(initial, shape))
    with pytest.raises(AttributeError, match=rf"{name}\.{field} .*write into it in place: "
                                             rf"{holder}\.{field}\[:\] = \.\.\."):
        setattr(rec, field, np.zeros(shape))
    with pytest.raises(AttributeError):
        delattr(rec, field)
    assert getattr(rec, field) is a
    getattr(rec, field)[...] = 4.0  # in place is the way
    assert np.all(getattr(rec, field) == 4.0)
    # an augmented assignment works in place, then assigns the same array back: allowed
    if holder == "out":
        exec(f"rec.{field} *= 0.5", {"rec": rec})
    else:
        exec(f"rec.{field} -= 1.0", {"rec": rec})
    assert getattr(rec, field) is a and np.all(a == (2.0 if holder == "out" else 3.0))


@pytest.mark.parametrize("name", RECORDS)
def test_scalars_stay_writable_and_no_other_attribute_can_be_added(name):
    make, _, _, scalars = RECORDS[name]
    rec = make()
    for k, v in scalars.items():
        setattr(rec, k, v)
        assert getattr(rec, k) == v
    with pytest.raises(AttributeError):
        rec.not_a_field = 1.0  # __slots__: a misspelt field is an error, not a new attribute


def test_a_buffer_handed_in_is_shared_and_checked():
    q, al = np.arange(7.0), np.full(2, 0.3)
    st = MasterState(q_rad=q, arm_lengths_m=al)
    assert st.q_rad is q and st.arm_lengths_m is al
    np.testing.assert_array_equal(st.q_rad, np.arange(7.0))  # used as is: its values kept
    fin = FeedbackInput(q_h_rad=st.q_rad, q_d0_rad=st.q_rad)
    st.q_rad[2] = 9.0
    assert fin.q_h_rad[2] == fin.q_d0_rad[2] == 9.0
    for bad in (np.zeros(7, dtype=np.float32), np.zeros(6), np.zeros((7, 1)), [0.0] * 7):
        with pytest.raises(TypeError, match=r"MasterState: q_rad must be a float64 numpy array of shape \(7,\)"):
            MasterState(q_rad=bad)
    with pytest.raises(TypeError, match=r"FeedbackInput: jac_p .*\(3, 7\)"):
        FeedbackInput(jac_p=np.zeros((6, 7)))


def test_the_master_station_shares_the_memory_its_comment_lists():
    from pathlib import Path

    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    s = build_session(load_profile(Path(__file__).resolve().parents[2] / "profiles/demo.toml"),
                      RunOptions(duration_s=0.1, record=False))
    try:
        m = s.master
        smp, st, fin = m.sample, m.state, m.fin
        assert st.q_rad is smp.q_rad and fin.q_h_rad is st.q_rad and fin.q_d0_rad is st.q_rad
        assert st.dq_rad_s is smp.dq_rad_s and fin.dq_h_rad_s is st.dq_rad_s and fin.dq_d0_rad_s is st.dq_rad_s
        assert st.arm_lengths_m is smp.arm_lengths_m and np.all(np.isnan(st.arm_lengths_m))
        assert fin.jac_p is m.exo.jac_p and fin.p_act_m is m.exo.ee_pos_m
        # the station's parts are frozen records
        from exoframe.runtime.parts import MasterParts, SlaveParts, StationIO

        for cls in (MasterParts, SlaveParts, StationIO):
            assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    finally:
        s.master.shutdown()
        s.slave.shutdown()
