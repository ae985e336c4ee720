"""The in-process link's zero-delay channel (one slot) against the general queue it short-cuts."""

import numpy as np

from exoframe.link.inprocess import InProcessLink, _Channel
from exoframe.messages import MasterSample


def test_zero_delay_channel_delivers_and_counts_exactly_like_the_queue():
    fast = _Channel(MasterSample, 0)
    ref = _Channel(MasterSample, 0)
    del ref.push, ref.pop_latest  # the class's general queue path
    assert fast.push != ref.push
    rng = np.random.default_rng(3)
    rec, out_f, out_r = MasterSample(), MasterSample(), MasterSample()
    seq = 0
    for _ in range(400):
        if rng.random() < 0.6:  # bursts of sends without a poll, and polls with nothing new
            seq += 1
            rec.seq = seq
            rec.q_rad[:] = rng.normal(size=7)
            fast.push(rec)
            ref.push(rec)
        else:
            got_f, got_r = fast.pop_latest(out_f), ref.pop_latest(out_r)
            assert got_f == got_r
            if got_f:
                assert out_f.to_bytes() == out_r.to_bytes()
        assert fast.stats() == ref.stats()
    assert fast.stats()["dropped"] > 0 and fast.stats()["received"] > 0


def test_a_delayed_link_still_holds_records_back():
    link = InProcessLink(delay_ticks=2)
    rec, out = MasterSample(), MasterSample()
    got = []
    for k in range(1, 6):
        rec.seq = k
        link.master.send_sample(rec, 0.0)
        got.append(out.seq if link.slave.poll_sample(out, 0.0) else None)
    assert got == [None, None, 1, 2, 3]
