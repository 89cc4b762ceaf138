"""The plant node's sensor frames: one sample per sampling instant, only the channels due,
and readings equal to plant_emulator.sensors.sample's to the bit."""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from can_io.codec import load_codec
from can_io.contract import INPUT_SIGNALS
from can_io.nodes.plant import TxTiming
from plant_emulator.params import load_params
from plant_emulator.plant import Plant, TipForce
from plant_emulator.sensors import CHANNELS, sample, sample_raw
from tools.core.nodes import make_plant_node
from tools.core.scenario import Scenario, end_us

CODEC = load_codec()
#: the sensor channel each sensor signal carries, by the bus contract
SENSOR_CHANNEL = {signal.signal: signal.plant_value for signal in INPUT_SIGNALS if signal.plant_value in CHANNELS}
PARAMS = load_params()


def swaying_plant(seed: int) -> Plant:
    plant = Plant(PARAMS, 45.0, 150.0, 40.0, seed=seed)
    plant.apply_disturbance(TipForce(start_us=0, duration_us=300_000, peak_n=800.0))
    plant.set_command(0.3)
    return plant


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1),
       st.lists(st.tuples(st.integers(1, 30_000), st.lists(st.sampled_from(CHANNELS), min_size=1, max_size=5,
                                                            unique=True)), min_size=1, max_size=25))
def test_sample_raw_reads_what_sample_reads_to_the_bit(seed: int, steps: list[tuple[int, list[str]]]) -> None:
    full, partial = swaying_plant(seed), swaying_plant(seed)
    for dt_us, channels in steps:
        full.advance(dt_us)
        partial.advance(dt_us)
        readings = sample(full).raw
        assert sample_raw(partial, tuple(channels)) == [readings[channel] for channel in channels]
    assert partial.sensor_state.gyro_bias_rad_s == full.sensor_state.gyro_bias_rad_s  # the drift walked alike


def test_frames_carry_the_sample_of_their_instant_and_instants_share_one() -> None:
    """Messages on their own phases and two sharing one: each frame equals a sample() taken
    at its sampling instant, one sample per distinct instant, in time order."""
    timing = {"TipGyro": TxTiming(1_000), "StrainGauge": TxTiming(3_500), "AngleEncoder": TxTiming(3_500),
              "LengthLoad": TxTiming(6_000), "HandLever": TxTiming(8_000)}
    scenario = Scenario(duration_s=0.3, timing=timing, seed=5)
    node = make_plant_node(scenario, CODEC)
    reference = make_plant_node(scenario, CODEC).plant  # the same plant, sampled with sample()
    sent: list[tuple[int, int, bytes]] = []
    t_us = node.next_activation()
    while t_us < end_us(scenario):
        sent += [(t_us, frame.frame_id, frame.data) for _, frame in node.activate(t_us)]
        t_us = node.next_activation()
    by_instant: dict[int, dict[str, int]] = {}
    for t, frame_id, data in sent:
        message = CODEC.by_id[frame_id]
        if message.name != "HandLever":
            values = message.as_dict(message.decode(data).values)
            by_instant.setdefault(t, {}).update({SENSOR_CHANNEL[name]: raw for name, raw in values.items()})
    assert sorted({t % 10_000 for t in by_instant}) == [1_000, 3_500, 6_000]  # length/load every 100 ms
    for t in sorted(by_instant):
        reference.advance(t - reference.t_us)
        readings = sample(reference).raw
        assert by_instant[t] == {channel: readings[channel] for channel in by_instant[t]}, t
