"""The conformance kits can fail: each is fed a deliberately broken plugin and must name what is broken."""

from __future__ import annotations

import numpy as np
import pytest

from exoframe.builtin.feedback_none import NoFeedback
from exoframe.builtin.joint_copy import JointCopyMapping
from exoframe.builtin.sim_master import SimExoMaster
from exoframe.exceptions import ConformanceError, ExoframeError
from exoframe.kinds.base import PluginConfig
from exoframe.testing import check_feedback, check_mapping, check_master, check_slave


# -- master ---------------------------------------------------------------------------------------------------
class NaNAfterStart(SimExoMaster):
    """Reads NaN joint rates from the 50th tick on."""

    def __init__(self, config, context):
        super().__init__(config, context)
        self.n = 0

    def read(self, t_s, state):
        super().read(t_s, state)
        self.n += 1
        if self.n >= 50:
            state.dq_rad_s[2] = np.nan


class StopsOnce(SimExoMaster):
    """safe_stop() works once, then raises."""

    stopped = False

    def safe_stop(self):
        if self.stopped:
            raise RuntimeError("already stopped")
        self.stopped = True
        super().safe_stop()

    def close(self):
        pass


class KeepsReadings(SimExoMaster):
    """Keeps every reading in a list (memory grows per tick)."""

    def __init__(self, config, context):
        super().__init__(config, context)
        self.log = []

    def read(self, t_s, state):
        super().read(t_s, state)
        self.log.append(float(state.q_rad[0]))


class CloseNeedsStart(SimExoMaster):
    """close() of a device that never started fails."""

    started = False

    def start(self):
        super().start()
        self.started = True

    def close(self):
        if not self.started:
            raise AttributeError("no bus to release")


def _master(cls):
    return lambda ctx: cls(cls.Config(), ctx)


def test_check_master_passes_the_reference_device():
    out = check_master(_master(SimExoMaster), n_ticks=60)
    assert out["growth_bytes_per_call"] <= 8.0 and out["senses_arm_length"]


@pytest.mark.parametrize("cls, words", [
    (NaNAfterStart, "NaNAfterStart: read(): MasterState.dq_rad_s is not finite"),
    (StopsOnce, "StopsOnce: safe_stop() raised on the second call (RuntimeError: already stopped)"),
    (KeepsReadings, "KeepsReadings: read() + write() allocates: traced memory grew"),
    (CloseNeedsStart, "CloseNeedsStart: close() of a device that never started raised"),
])
def test_check_master_names_the_broken_part(cls, words):
    with pytest.raises(AssertionError) as e:
        check_master(_master(cls), n_ticks=60)
    assert str(e.value).startswith(words)
    assert isinstance(e.value, ConformanceError) and isinstance(e.value, ExoframeError)


def test_check_master_failing_factory_must_fail():
    with pytest.raises(AssertionError, match="failing_factory's device started; it must raise from start()"):
        check_master(_master(SimExoMaster), n_ticks=20, failing_factory=_master(SimExoMaster))


def test_check_master_rejects_a_mutable_config():
    class Loose(PluginConfig):
        model_config = {"frozen": False, "extra": "allow"}

    class LooseMaster(SimExoMaster):
        Config = Loose

    with pytest.raises(AssertionError, match="LooseMaster: Config must be frozen with extra='forbid'"):
        check_master(lambda ctx: LooseMaster(SimExoMaster.Config(), ctx))


# -- mapping (on a pybullet Panda) ----------------------------------------------------------------------------
class FrozenJointCopy(JointCopyMapping):
    """Latches at reset and then never follows the operator: the slave stays where it was, the target moves."""

    def map(self, sample, slave_state, out):
        super().map(sample, slave_state, out)
        out.q_rad[:] = self._q_latched

    def reset(self, sample, slave_state):
        super().reset(sample, slave_state)
        self._q_latched = slave_state.q_rad.copy()


class NaNJointCopy(JointCopyMapping):
    def map(self, sample, slave_state, out):
        super().map(sample, slave_state, out)
        out.dq_rad_s[0] = np.inf


def _panda():
    pytest.importorskip("exoframe_pybullet")
    from exoframe_pybullet.slave import PybulletSlave

    return lambda ctx: PybulletSlave(PybulletSlave.Config(), ctx)


def test_check_mapping_passes_the_reference_mapping():
    out = check_mapping(lambda ctx: JointCopyMapping(JointCopyMapping.Config(), ctx), _panda())
    assert out["tracking_error_m"] < 2e-3 and out["jump_rad"] < 1e-6


@pytest.mark.parametrize("cls, words", [
    (FrozenJointCopy, "FrozenJointCopy: after a 0.01 m / 0.02 rad move of the operator and 250 ticks, the slave's "
                      "end-effector"),
    (NaNJointCopy, "NaNJointCopy: map(): MappingResult.dq_rad_s is not finite"),
])
def test_check_mapping_names_the_broken_part(cls, words):
    with pytest.raises(AssertionError) as e:
        check_mapping(lambda ctx: cls(cls.Config(), ctx), _panda())
    assert str(e.value).startswith(words)
    if cls is FrozenJointCopy:
        assert "map() does not drive the slave's forward kinematics to its target" in str(e.value)


# -- feedback -------------------------------------------------------------------------------------------------
class PushesInFreeSpace(NoFeedback):
    def compute(self, inp, out):
        super().compute(inp, out)
        out.tau_ff_nm[0] = 0.5


class RemembersForce(NoFeedback):
    """Keeps a running force sum that reset() forgets to clear."""

    def __init__(self, config, context):
        super().__init__(config, context)
        self.acc = np.zeros(3)

    def compute(self, inp, out):
        super().compute(inp, out)
        if inp.feedback_ok:
            self.acc += inp.f_ref_n * 1e-3
            out.tau_ff_nm[:3] = self.acc


class LogsForce(NoFeedback):
    def __init__(self, config, context):
        super().__init__(config, context)
        self.log = []

    def compute(self, inp, out):
        super().compute(inp, out)
        self.log.append(inp.f_ref_n.copy())


class AlphaTwo(NoFeedback):
    def compute(self, inp, out):
        super().compute(inp, out)
        out.alpha = 2.0


def test_check_feedback_passes_the_reference_strategy():
    out = check_feedback(lambda ctx: NoFeedback(NoFeedback.Config(), ctx))
    assert out["tau_ff_max_nm"] == 0.0 and out["reset_difference"] == 0.0


@pytest.mark.parametrize("cls, words", [
    (PushesInFreeSpace, "PushesInFreeSpace: free space (F_ref = 0, feedback_ok False) must give tau_ff = 0"),
    (RemembersForce, "RemembersForce: reset() does not clear the strategy's state"),
    (LogsForce, "LogsForce: compute() allocates: traced memory grew"),
    (AlphaTwo, "AlphaTwo: compute(): FeedbackOutput.alpha must be a number in [0, 1], got 2.0"),
])
def test_check_feedback_names_the_broken_part(cls, words):
    with pytest.raises(AssertionError) as e:
        check_feedback(lambda ctx: cls(cls.Config(), ctx))
    assert str(e.value).startswith(words)


# -- slave ----------------------------------------------------------------------------------------------------
def test_check_slave_names_a_drifting_hold():
    pytest.importorskip("example_slave")
    from example_slave.slave import ExampleSlave

    class DriftingSlave(ExampleSlave):
        """Creeps 1 mrad per step once told to hold."""

        holding = False

        def hold(self):
            super().hold()
            self.holding = True

        def step(self):
            super().step()
            if self.holding:
                self._target += 1e-3  # the held target creeps

    with pytest.raises(AssertionError, match=r"DriftingSlave: hold\(\): joints drifted"):
        check_slave(lambda ctx: DriftingSlave(ExampleSlave.Config(), ctx))


def test_check_slave_names_a_bad_contact_normal():
    pytest.importorskip("example_slave")
    from example_slave.slave import ExampleSlave

    class ScaledNormal(ExampleSlave):
        """Declares ReportsContactNormal and writes the force (not its direction)."""

        reports_contact_normal = True

        def contact_normal_into(self, out):
            out[:] = (0.0, 0.0, 12.0)
            return True

    class Silent(ScaledNormal):
        def contact_normal_into(self, out):
            out[:] = 0.0
            return False

    with pytest.raises(AssertionError, match=r"ScaledNormal: contact_normal_into\(\): returned True with .* not a "
                                             r"finite unit vector"):
        check_slave(lambda ctx: ScaledNormal(ExampleSlave.Config(), ctx))
    with pytest.raises(AssertionError, match=r"Silent: contact_normal_into\(\): returned False but wrote"):
        check_slave(lambda ctx: Silent(ExampleSlave.Config(), ctx))
    assert not check_slave(lambda ctx: ExampleSlave(ExampleSlave.Config(), ctx))["reports_contact_normal"]


# -- feedback: the three broken strategies of issue 31 (each a one-line change of C1, force reflection) -------
from exoframe.builtin.feedback_reflection import ForceReflection  # noqa: E402


class FlippedReflection(ForceReflection):
    """Renders -J^T F_ref: pulls the operator's hand into the obstacle."""

    def compute(self, inp, out):
        super().compute(inp, out)
        out.tau_ff_nm *= -1.0


class FortyTimesReflection(ForceReflection):
    """40x the reflected torque (the issue's tau_ff_max_nm 59.3 case)."""

    def compute(self, inp, out):
        super().compute(inp, out)
        out.tau_ff_nm *= 40.0


class AllocatingReflection(ForceReflection):
    """Right numbers, but J^T F_ref into a new array every tick (a view and a result, freed on the line)."""

    def compute(self, inp, out):
        out.q_d_rad[:] = inp.q_d0_rad
        out.dq_d_rad_s[:] = inp.dq_d0_rad_s
        out.alpha = 1.0
        out.tau_ff_nm[:] = inp.jac_p.T @ inp.f_ref_n if inp.feedback_ok else 0.0


@pytest.mark.parametrize("cls, words", [
    (FlippedReflection, "FlippedReflection: sign flip: the torque renders a force [-5.0, 3.0, -4.0] N"),
    (FortyTimesReflection, "FortyTimesReflection: unbounded gain: |tau_ff|"),
    (AllocatingReflection, "AllocatingReflection: compute() allocates per tick"),
])
def test_check_feedback_rejects_the_issue_31_strategies(cls, words):
    with pytest.raises(AssertionError) as e:
        check_feedback(lambda ctx: cls(cls.Config(), ctx))
    assert str(e.value).startswith(words), str(e.value)


def test_check_feedback_measures_the_reflection_it_passes():
    out = check_feedback(lambda ctx: ForceReflection(ForceReflection.Config(), ctx))
    # C1 is J^T F_ref exactly: the rendered force is F_ref itself, and |J^T F| <= ||J||_2 |F|
    assert out["force_cosine"] == pytest.approx(1.0, abs=1e-9)
    assert 0.0 < out["gain_ratio"] <= 1.0 + 1e-9
    assert out["temporary_bytes_max"] >= 0 and out["allocating_calls"] < 500
