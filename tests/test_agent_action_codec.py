"""The 180-way action codec (docs/architecture.md) by hand-computed examples and a full round trip."""

import math

import pytest

from avsn import action_codec as codec


def test_constants_of_the_paper():
    assert codec.NUM_ACTIONS == 180
    assert codec.SPEEDS_MPS == (-0.5, 0.0, 0.2, 0.35, 0.7)
    assert len(codec.HEADING_OFFSETS_RAD) == 12
    assert codec.HEADING_OFFSETS_RAD[0] == pytest.approx(-math.pi)
    assert codec.HEADING_OFFSETS_RAD[6] == pytest.approx(0.0)
    assert codec.HEADING_OFFSETS_RAD[11] == pytest.approx(5 * math.pi / 6)  # [-pi, pi): pi excluded
    steps = [b - a for a, b in zip(codec.HEADING_OFFSETS_RAD, codec.HEADING_OFFSETS_RAD[1:], strict=False)]
    assert all(s == pytest.approx(math.pi / 6) for s in steps)


@pytest.mark.parametrize(
    ("index", "speed", "heading", "pan_delta"),
    [
        (0, -0.5, -math.pi, +1),  # (0 * 12 + 0) * 3 + 0
        (1, -0.5, -math.pi, 0),
        (2, -0.5, -math.pi, -1),
        (91, 0.2, 0.0, 0),  # (2 * 12 + 6) * 3 + 1: 0.2 m/s straight ahead, hold
        (105, 0.2, 5 * math.pi / 6, +1),  # 105 = 35 * 3 + 0 and 35 = 2 * 12 + 11
        (108, 0.35, -math.pi, +1),  # 108 = 36 * 3 + 0 and 36 = 3 * 12 + 0
        (179, 0.7, 5 * math.pi / 6, -1),  # (4 * 12 + 11) * 3 + 2
    ],
)
def test_decode_hand_examples(index, speed, heading, pan_delta):
    act = codec.decode(index)
    assert act.speed_mps == speed
    assert act.heading_offset_rad == pytest.approx(heading)
    assert act.pan_delta == pan_delta


def test_encode_hand_examples_and_round_trip():
    assert codec.encode(0, 0, 0) == 0
    assert codec.encode(2, 6, 1) == 91
    assert codec.encode(4, 11, 2) == 179
    seen = set()
    for s in range(5):
        for h in range(12):
            for p in range(3):
                i = codec.encode(s, h, p)
                a = codec.decode(i)
                assert (a.speed_i, a.heading_i, a.pan_i) == (s, h, p)
                seen.add(i)
    assert seen == set(range(180))


def test_velocity_command_of_heading_controller():
    straight = codec.decode(codec.encode(4, 6, 1))
    assert (straight.linear_mps, straight.angular_radps) == (0.7, 0.0)
    left_30 = codec.decode(codec.encode(2, 7, 1))  # +30 deg offset -> pi/6 rad/s with gain 1/s
    assert left_30.angular_radps == pytest.approx(math.pi / 6)
    behind = codec.decode(codec.encode(1, 0, 1))  # -pi offset saturates at the rate limit
    assert behind.linear_mps == 0.0 and behind.angular_radps == -codec.MAX_ANGULAR_RADPS


def test_apply_pan_moves_one_window_and_clips():
    assert codec.apply_pan(2, codec.PAN_LEFT) == 3
    assert codec.apply_pan(2, codec.PAN_RIGHT) == 1
    assert codec.apply_pan(2, codec.PAN_HOLD) == 2
    assert codec.apply_pan(4, codec.PAN_LEFT) == 4
    assert codec.apply_pan(0, codec.PAN_RIGHT) == 0


@pytest.mark.parametrize("bad", [-1, 180, 1000])
def test_out_of_range_index_is_an_error_naming_the_range(bad):
    with pytest.raises(codec.ActionError, match=r"0\.\.179"):
        codec.decode(bad)


def test_out_of_range_components_are_errors():
    with pytest.raises(codec.ActionError, match="speed_i"):
        codec.encode(5, 0, 0)
    with pytest.raises(codec.ActionError, match="heading_i"):
        codec.encode(0, 12, 0)
    with pytest.raises(codec.ActionError, match="pan_i"):
        codec.encode(0, 0, 3)
    with pytest.raises(codec.ActionError, match="vis_window"):
        codec.apply_pan(5, 1)


def test_hold_pan_keeps_speed_and_heading_and_holds_the_pan():
    for i in range(codec.NUM_ACTIONS):
        a, held = codec.decode(i), codec.decode(codec.hold_pan(i))
        assert (held.speed_i, held.heading_i, held.pan_i) == (a.speed_i, a.heading_i, codec.PAN_HOLD)
        assert not codec.pan_chosen(held.index, 0)
