"""The plant node's random frame loss (FrameFault kind ``loss``): each frame of the message in the
window is lost with the rate's probability, from the message's own stream seeded by the node's seed."""
from __future__ import annotations

import pytest

from can_io.codec import load_codec
from can_io.e2e import COUNTER_MODULUS
from can_io.nodes.plant import FrameFault
from tools.core.nodes import make_plant_node
from tools.core.scenario import Scenario, end_us

CODEC = load_codec()
GYRO = CODEC["TipGyro"]
START_US, END_US = 1_000_000, 9_000_000
#: the gyro frames sampled in the window: one a 10 ms cycle at 9 ms of it
IN_WINDOW = (END_US - START_US) // GYRO.cycle_time_us


def sent(scenario: Scenario) -> list[tuple[int, int, bytes]]:
    """(sampling time us, frame id, data) of every frame the scenario's plant node sends, alone on no bus."""
    node = make_plant_node(scenario, CODEC)
    frames = []
    t_us = node.next_activation()
    while t_us < end_us(scenario):
        frames += [(t_us, frame.frame_id, frame.data) for _, frame in node.activate(t_us)]
        t_us = node.next_activation()
    return frames


def with_loss(rate: float, seed: int = 3, message: str = "TipGyro") -> Scenario:
    return Scenario(lever="hold", duration_s=10.0, seed=seed,
                    faults=(FrameFault(message, "loss", START_US, END_US, rate),))


def gyro_times(frames: list[tuple[int, int, bytes]], inside: bool = True) -> list[int]:
    return [t for t, frame_id, _ in frames if frame_id == GYRO.frame_id and (START_US <= t < END_US) == inside]


def test_rate_0_drops_nothing_and_rate_1_every_frame_in_the_window_only() -> None:
    none, every = sent(with_loss(0.0)), sent(with_loss(1.0))
    assert len(gyro_times(none)) == IN_WINDOW
    assert gyro_times(every) == []
    assert gyro_times(every, inside=False) == gyro_times(none, inside=False) != []
    others = [frame for frame in none if frame[1] != GYRO.frame_id]
    assert others == [frame for frame in every if frame[1] != GYRO.frame_id]  # the other messages untouched


@pytest.mark.parametrize("rate", [0.05, 0.3])
def test_a_rate_loses_about_that_share_and_the_counter_shows_each_gap(rate: float) -> None:
    frames = sent(with_loss(rate))
    kept = [(t, data) for t, frame_id, data in frames if frame_id == GYRO.frame_id and START_US <= t < END_US]
    lost = IN_WINDOW - len(kept)
    share = lost / IN_WINDOW
    assert abs(share - rate) < 4 * (rate * (1 - rate) / IN_WINDOW) ** 0.5 + 1e-9  # within 4 binomial sigmas
    # the counter advances for a lost frame too (it was sent): the gap between two kept frames is their distance
    for (t0, data0), (t1, data1) in zip(kept, kept[1:]):
        counter0, counter1 = GYRO.decode(data0)[1], GYRO.decode(data1)[1]
        assert (counter1 - counter0) % COUNTER_MODULUS == ((t1 - t0) // GYRO.cycle_time_us) % COUNTER_MODULUS


def test_the_same_seed_loses_the_same_frames_another_seed_others_and_a_higher_rate_a_superset() -> None:
    first, again, other = (gyro_times(sent(with_loss(0.2, seed))) for seed in (3, 3, 4))
    assert first == again
    assert first != other
    assert set(gyro_times(sent(with_loss(0.4)))) < set(first)  # one draw a frame: lost at 0.2, lost at 0.4


def test_each_message_has_its_own_stream() -> None:
    alone = gyro_times(sent(with_loss(0.2)))
    both = Scenario(lever="hold", duration_s=10.0, seed=3, faults=(
        FrameFault("StrainGauge", "loss", START_US, END_US, 0.5), FrameFault("TipGyro", "loss", START_US, END_US, 0.2)))
    assert gyro_times(sent(both)) == alone


def test_a_rate_out_of_0_to_1_is_refused() -> None:
    from tools.errors import UserError

    with pytest.raises(UserError, match=r"loss rate 1.5 must lie in 0..1"):
        make_plant_node(with_loss(1.5), CODEC)
