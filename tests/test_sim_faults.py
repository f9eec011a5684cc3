"""FaultConfig parsing and the seeded fault pipe (no sockets: an explicit clock)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.sim import Direction, FaultConfig, ScriptedFailure
from mavplan.sim.faults import FaultPipe


def test_from_spec_reads_every_key():
    config = FaultConfig.from_spec(
        "loss=0.2,dup=0.05,reorder=0.05,delay=0.01,script=no-final-ack,ack=NO_SPACE"
    )
    assert config == FaultConfig(
        loss_up=0.2,
        loss_down=0.2,
        duplicate=0.05,
        reorder=0.05,
        delay_s=0.01,
        script=ScriptedFailure.WRITE_FINAL_ACK_NO_RESPONSE,
        error_ack=mavlink.MAV_MISSION_NO_SPACE,
    )


def test_from_spec_lets_one_direction_override_loss():
    config = FaultConfig.from_spec("loss_down=0.5, loss=0.1")
    assert (config.loss_up, config.loss_down) == (0.1, 0.5)


def test_from_spec_accepts_the_full_script_names():
    for failure in ScriptedFailure:
        assert FaultConfig.from_spec(f"script={failure.value}").script is failure
        assert FaultConfig.from_spec(f"script={failure.name}").script is failure


def test_empty_spec_is_no_fault():
    assert FaultConfig.from_spec("") == FaultConfig()
    assert FaultConfig.from_spec("none") == FaultConfig()
    assert not FaultConfig().link_faults


@pytest.mark.parametrize(
    ("spec", "says"),
    [
        ("loss=1.5", "probability in [0, 1]"),
        ("loss=abc", "'abc' is not a number"),
        ("jitter=0.1", "unknown key 'jitter'"),
        ("loss", "is not key=value"),
        ("delay=-1", "latency in seconds"),
        ("script=explode", "unknown scripted failure 'explode'"),
        ("ack=MAYBE", "unknown MAV_MISSION_RESULT 'MAYBE'"),
        ("dup=0.1,dup=0.2", "gives 'dup' twice"),
        ("loss=0.1,,dup=0.1", "empty entry"),
    ],
)
def test_bad_specs_raise_a_value_error_that_names_the_problem(spec, says):
    with pytest.raises(ValueError) as info:
        FaultConfig.from_spec(spec)
    assert says in str(info.value)


def _run(config: FaultConfig, seed: int, n: int = 200, msg_type: str = "MISSION_ITEM_INT"):
    pipe: FaultPipe[int] = FaultPipe(config, Direction.UP, seed)
    out = []
    for i in range(n):
        pipe.push(i, msg_type, now_s=float(i))
        out += pipe.pop_due(float(i))
    out += pipe.pop_due(1e9)
    return out, pipe.events


def test_same_seed_gives_the_same_faults():
    config = FaultConfig(loss_up=0.2, duplicate=0.1, reorder=0.1)
    assert _run(config, 3) == _run(config, 3)
    assert _run(config, 3)[0] != _run(config, 4)[0]


def test_loss_drops_about_its_share_and_nothing_else_changes():
    out, events = _run(FaultConfig(loss_up=0.25), seed=1, n=400)
    lost = {e.index for e in events}
    assert all(e.action == "lost" for e in events)
    assert 60 <= len(lost) <= 140
    assert out == [i for i in range(400) if i not in lost]  # order kept


def test_downlink_loss_does_not_touch_the_uplink():
    out, events = _run(FaultConfig(loss_down=1.0), seed=1, n=50)
    assert out == list(range(50)) and events == []


def test_duplicates_are_delivered_twice():
    out, events = _run(FaultConfig(duplicate=1.0), seed=1, n=5)
    assert out == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]
    assert [e.action for e in events] == ["duplicated"] * 5


def test_a_reordered_packet_arrives_after_its_successor():
    pipe: FaultPipe[str] = FaultPipe(FaultConfig(reorder=1.0), Direction.DOWN, 0)
    pipe.push("a", "X", 0.0)
    assert pipe.pop_due(0.0) == []
    pipe.push("b", "X", 0.01)
    assert pipe.pop_due(0.01) == ["b", "a"]


def test_a_held_packet_without_successor_is_released_after_the_hold():
    pipe: FaultPipe[str] = FaultPipe(
        FaultConfig(reorder=1.0), Direction.DOWN, 0, reorder_hold_s=0.2
    )
    pipe.push("a", "X", 0.0)
    assert pipe.pop_due(0.1) == []
    assert pipe.pop_due(0.25) == ["a"]


def test_delay_holds_each_packet_for_the_latency():
    pipe: FaultPipe[str] = FaultPipe(FaultConfig(delay_s=0.5), Direction.UP, 0)
    pipe.push("a", "X", 1.0)
    assert pipe.next_release_s() == 1.5
    assert pipe.pop_due(1.4) == []
    assert pipe.pop_due(1.5) == ["a"]


def test_each_message_type_has_its_own_stream():
    """Heartbeats interleaved or not, the n-th item meets the same fate."""
    config = FaultConfig(loss_up=0.5)
    alone: FaultPipe[int] = FaultPipe(config, Direction.UP, 9)
    mixed: FaultPipe[int] = FaultPipe(config, Direction.UP, 9)
    for i in range(50):
        alone.push(i, "MISSION_ITEM_INT", 0.0)
        mixed.push(-1, "HEARTBEAT", 0.0)
        mixed.push(i, "MISSION_ITEM_INT", 0.0)
    items = [i for i in mixed.pop_due(1.0) if i >= 0]
    assert alone.pop_due(1.0) == items
