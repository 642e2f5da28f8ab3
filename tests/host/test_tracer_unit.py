"""The tracer's pieces without a stack: column decoding against cantools,
placing frames on the timeline, counting, sinks' argument checks."""

from __future__ import annotations

import numpy as np
import pytest

from armproto import ArmhilError
from armproto.dbc import db, encode
from armhil.columns import decode_columns
from armhil.trace import Tracer
from armhil.trace_sinks import check_connect_url
from helpers.trace import read_rrd, series

pytestmark = pytest.mark.unit

COLUMN_MESSAGES = ("ENCODER_FEEDBACK", "SETPOINT_TRACE", "TORQUE_SETPOINT", "PLANT_EE", "GOAL_STATUS",
                   "PARAM_ACK", "FW_STATUS", "CART_GOAL")


@pytest.mark.parametrize("message", COLUMN_MESSAGES)
def test_column_decoding_equals_cantools(message):
    m = db().get_message_by_name(message)
    rng = np.random.default_rng(7)
    payloads = [bytes(rng.integers(0, 256, m.length, dtype=np.uint8)) for _ in range(2000)]
    cols = decode_columns(message, b"".join(payloads))
    for k, p in enumerate(payloads):
        ref = m.decode(p, decode_choices=False, scaling=True)
        for name, value in ref.items():
            assert cols[name][k] == pytest.approx(value, rel=0, abs=1e-12), (name, k)


def enc(tick, q0=0.0):
    return encode("ENCODER_FEEDBACK", 1, ENC_TICK=tick % 128, ENC_Q0=q0, ENC_Q1=0.0, ENC_Q2=0.0)


def tq(tick, tau0=0.0):
    return encode("TORQUE_SETPOINT", 1, TQ_TICK=tick % 128, TQ_BRAKE=0, TQ_TAU0=tau0, TQ_TAU1=0, TQ_TAU2=0)


def test_frames_are_placed_on_their_tick_even_out_of_order(tmp_path):
    t = Tracer(tmp_path / "x.rrd")
    t.on_message_received(tq(0))                   # before any encoder frame: unplaced
    for k in range(300):
        t.on_message_received(enc(k, q0=k * 1e-3))
        if k == 150:
            t.on_message_received(tq(152, tau0=1.5))   # overtook encoder frames 151 and 152
        elif k not in (151, 152):
            t.on_message_received(tq(k, tau0=k / 10))
        if k == 200:
            t.on_message_received(tq(190, tau0=19.0))  # a late answer: 10 ticks back
    t.on_message_received(enc(305))                # ticks 300..304 never arrived
    t.close()
    c = t.counters()
    assert c["unplaced"]["torque"] == 1 and c["lost"] == 0 and c["encoder_gaps"] == 5
    rec = read_rrd(tmp_path / "x.rrd")
    steps, tau = series(rec, "/arm/joint_0/torque")
    steps //= 1_000_000
    assert tau[steps == 152].tolist() == [1.5]
    assert sorted(tau[steps == 190].tolist()) == [19.0, 19.0]
    assert series(rec, "/arm/joint_0/measured")[0][-1] == 305 * 1_000_000


def test_decimation_keeps_every_nth_tick_and_counts_the_rest(tmp_path):
    t = Tracer(tmp_path / "x.rrd", decimate=4)
    for k in range(1000):
        t.on_message_received(enc(k))
    t.close()
    c = t.counters()
    assert c["written"]["measured"] == 250 and c["decimated"]["measured"] == 750 and c["lost"] == 0


@pytest.mark.parametrize("url", ["rerun+http://10.0.0.5:9876/proxy", "http://127.0.0.1:9876/proxy",
                                 "rerun+http://127.0.0.1:9876/", "rerun+http://example.com:9876/proxy"])
def test_connect_urls_off_loopback_or_malformed_are_refused(url):
    with pytest.raises(ArmhilError):
        check_connect_url(url)
    assert check_connect_url("rerun+http://127.0.0.1:9876/proxy")
