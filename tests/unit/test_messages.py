import numpy as np
import pytest

from exoframe.messages import MAGIC, MAX_SLAVE_DOF, VERSION, MasterSample, MessageError, SlaveReport


def test_master_sample_round_trip_is_exact():
    rng = np.random.default_rng(1)
    a = MasterSample()
    a.session_id, a.seq, a.t_send_s, a.echo_seq, a.echo_t_s, a.flags = 0xDEADBEEF, 2**40 + 3, 12.5, 9, 11.25, 5
    for arr in (a.q_rad, a.dq_rad_s, a.ee_pos_m, a.ee_quat_xyzw, a.arm_lengths_m):
        arr[:] = rng.normal(size=arr.shape)
    b = MasterSample()
    b.from_bytes(a.to_bytes())
    assert (b.session_id, b.seq, b.t_send_s, b.echo_seq, b.echo_t_s, b.flags) == \
        (0xDEADBEEF, 2**40 + 3, 12.5, 9, 11.25, 5)
    for x, y in ((a.q_rad, b.q_rad), (a.ee_quat_xyzw, b.ee_quat_xyzw), (a.arm_lengths_m, b.arm_lengths_m)):
        assert np.array_equal(x, y)


def test_fixed_size_and_little_endian_layout():
    a = MasterSample()
    a.seq = 1
    raw = a.to_bytes()
    assert len(raw) == MasterSample.nbytes() == 252
    assert raw[:2] == MAGIC.to_bytes(2, "little") and raw[2] == VERSION and raw[3] == 1
    # seq sits after magic(2) version(1) kind(1) session_id(4)
    assert int.from_bytes(raw[8:16], "little") == 1
    assert len(SlaveReport().to_bytes()) == SlaveReport.nbytes()


def test_views_write_through_to_the_wire():
    a = SlaveReport()
    a.n_dof = 7
    a.wrench_n[:] = [1, 2, 3, 4, 5, 6]
    b = SlaveReport()
    b.from_bytes(a.to_bytes())
    assert b.n_dof == 7 and b.wrench_n.tolist() == [1, 2, 3, 4, 5, 6]
    with pytest.raises(ValueError, match="n_dof"):
        a.n_dof = MAX_SLAVE_DOF + 1


@pytest.mark.parametrize("mutate, match", [
    (lambda b: b[:-1], "bytes, expected"),
    (lambda b: b"\x00\x00" + b[2:], "bad magic"),
    (lambda b: b[:2] + bytes([VERSION + 1]) + b[3:], "version"),
    (lambda b: b[:3] + bytes([2]) + b[4:], "kind"),
])
def test_malformed_bytes_are_rejected_and_leave_the_record_untouched(mutate, match):
    a = MasterSample()
    a.seq = 42
    target = MasterSample()
    target.seq = 7
    with pytest.raises(MessageError, match=match):
        target.from_bytes(mutate(a.to_bytes()))
    assert target.seq == 7


def test_copy_from_copies_everything():
    a, b = SlaveReport(), SlaveReport()
    a.seq = 3
    a.q_rad[:] = 1.0
    b.copy_from(a)
    assert b.seq == 3 and np.all(b.q_rad == 1.0)
    a.q_rad[:] = 2.0
    assert np.all(b.q_rad == 1.0)  # a copy, not shared memory


def test_header_and_stamp_are_the_properties_in_one_call_and_touch_nothing_else():
    import numpy as np

    from exoframe.messages import MasterSample, SlaveReport

    m = MasterSample()
    m.session_id = 0xDEADBEEF
    m.q_rad[:] = np.arange(7.0)
    m.arm_lengths_m[:] = (0.3, 0.25)
    m.stamp(2 ** 63 + 5, 12.5, 41, 12.25, 0b101)
    assert (m.seq, m.t_send_s, m.echo_seq, m.echo_t_s, m.flags) == (2 ** 63 + 5, 12.5, 41, 12.25, 0b101)
    assert m.header() == (0xDEADBEEF, 2 ** 63 + 5, 12.5, 41, 12.25, 0b101)
    np.testing.assert_array_equal(m.q_rad, np.arange(7.0))
    np.testing.assert_array_equal(m.arm_lengths_m, (0.3, 0.25))
    copy = MasterSample()
    copy.from_bytes(m.to_bytes())  # magic, version and kind still valid
    assert copy.header() == m.header()
    r = SlaveReport()
    r.n_dof = 7
    r.q_rad[:7] = 1.5
    r.stamp(3, 0.5, 2, 0.25, 0b11, 9)
    assert (r.seq, r.t_send_s, r.echo_seq, r.echo_t_s, r.flags, r.fault_code, r.n_dof) == (3, 0.5, 2, 0.25, 3, 9, 7)
    assert np.all(r.q_rad[:7] == 1.5)
    r.seq = 4  # the properties and the one-call read agree both ways
    assert r.header()[1] == 4


def test_the_passivity_energies_cross_the_wire():
    """The passivity layer's port energies travel in both records (what a Zenoh link sends is to_bytes)."""
    m, s = MasterSample(), SlaveReport()
    m.energy_j[:] = (0.25, 0.125, 0.5)
    s.energy_j[:] = (1.5, 0.75)
    m2, s2 = MasterSample(), SlaveReport()
    m2.from_bytes(m.to_bytes())
    s2.from_bytes(s.to_bytes())
    assert list(m2.energy_j) == [0.25, 0.125, 0.5] and list(s2.energy_j) == [1.5, 0.75]
