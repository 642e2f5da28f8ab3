"""The PyBullet plant against the coursework's closed-form model (no CAN)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers.plant_model import arm, fk, gravity_torque, izz_joint0
from sim_bridge import PlantError
from sim_bridge.plant import Plant
from sim_bridge.urdf import ArmParams, urdf_text

pytestmark = pytest.mark.unit


def test_fk_matches_closed_form_for_random_q(plant):
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(-3.1415, 3.1415, 3)
        plant.reset(q)
        np.testing.assert_allclose(plant.joint_positions(), q, atol=1e-12)
        worst = max(worst, float(np.abs(plant.ee_position() - fk(q)).max()))
    assert worst < 1e-6, f"worst FK disagreement {worst:.3e} m"


def test_fk_conventions_at_named_poses(plant):
    # q = 0: straight along +x at height l0; +q1 raises; +q0 turns towards +y.
    plant.reset([0, 0, 0])
    np.testing.assert_allclose(plant.ee_position(), [2.0, 0.0, 1.0], atol=1e-6)
    plant.reset([0, math.pi / 2, 0])
    np.testing.assert_allclose(plant.ee_position(), [0.0, 0.0, 3.0], atol=1e-6)
    plant.reset([math.pi / 2, 0, 0])
    np.testing.assert_allclose(plant.ee_position(), [0.0, 2.0, 1.0], atol=1e-6)
    plant.reset([0, 0, math.pi / 2])
    np.testing.assert_allclose(plant.ee_position(), [1.0, 0.0, 2.0], atol=1e-6)


def test_fk_with_other_link_lengths(robot_cfg):
    cfg = {**robot_cfg, "geometry": {**robot_cfg["geometry"], "links_m": [0.7, 1.3, 0.4]}}
    with Plant(cfg) as pl:
        for q in ([0.3, -0.4, 1.1], [-2.0, 2.5, -0.3]):
            pl.reset(q)
            assert np.abs(pl.ee_position() - fk(q, (0.7, 1.3, 0.4))).max() < 1e-6


def test_home_pose_from_config_and_override(robot_cfg):
    with Plant(robot_cfg) as pl:
        np.testing.assert_allclose(pl.joint_positions(), robot_cfg["home"]["q_rad"], atol=1e-12)
    with Plant(robot_cfg, home=[0.1, 0.2, 0.3]) as pl:
        np.testing.assert_allclose(pl.joint_positions(), [0.1, 0.2, 0.3], atol=1e-12)
        assert pl.sim_time_s == 0.0


@pytest.mark.parametrize("payload", [None, 30.0])
def test_masses_and_inertias_read_back(robot_cfg, payload):
    with Plant(robot_cfg, payload_kg=payload) as pl:
        for k in range(3):
            m, inertia = pl.dynamics_info(f"link_{k}")
            assert m == pytest.approx(robot_cfg["mass"]["link_mass_kg"][k], abs=1e-12)
            np.testing.assert_allclose(inertia, [robot_cfg["mass"]["link_inertia_kgm2"][k]] * 3, atol=1e-12)
            m, inertia = pl.dynamics_info(f"casing_{k}")
            assert m == pytest.approx(1e-3, abs=1e-15)
            np.testing.assert_allclose(inertia, [1e-3] * 3, atol=1e-15)
        ee = sum(pl.dynamics_info(n)[0] for n in ("ee_box_pos", "ee_box_neg"))
        expected = robot_cfg["mass"]["ee_mass_kg"] if payload is None else payload
        assert ee == pytest.approx(expected, rel=1e-12)
        assert pl.params.ee_mass_kg == expected


def test_urdf_joint_limits_and_efforts_in_file(robot_cfg):
    text = urdf_text(ArmParams.from_config(robot_cfg))
    assert text.count('lower="-3.1415" upper="3.1415"') == 3
    assert text.count('effort="3000.0"') == 3
    assert 'axis xyz="0 0 1"' in text and text.count('axis xyz="0 -1 0"') == 2


def test_gravity_sag_with_zero_torque(plant):
    plant.reset([0.0, 0.0, 0.0])
    for _ in range(200):
        plant.step([0, 0, 0])
    q = plant.joint_positions()
    assert q[1] < -0.05, f"q1 should fall from horizontal, got {q[1]}"
    assert abs(q[0]) < 1e-9, "joint 0 is vertical: gravity must not turn it"
    assert plant.sim_time_s == pytest.approx(0.2)


@pytest.mark.parametrize("payload", [None, 30.0])
def test_gravity_torque_holds_pose(robot_cfg, payload):
    """The model's gravity torque holds the arm: < 1e-4 rad drift in 0.5 s.

    The same run with the torque 1 % short must drift beyond that bound
    (so the test can tell a wrong mass or COM from a right one).
    """
    q = np.array([0.3, 0.4, -0.7])
    tol_rad = 1e-4
    with Plant(robot_cfg, payload_kg=payload, home=q) as pl:
        tau = gravity_torque(arm(payload), q)
        for _ in range(500):
            pl.step(tau)
        drift = np.abs(pl.joint_positions() - q).max()
        assert drift < tol_rad, f"drift {drift:.2e} rad"
        pl.reset(q)
        for _ in range(500):
            pl.step(0.99 * tau)
        assert np.abs(pl.joint_positions() - q).max() > tol_rad


@pytest.mark.parametrize("q, payload", [([0.0, 0.0, 0.0], None), ([0.5, 1.0, -0.6], None),
                                        ([0.0, 0.0, 0.0], 30.0)])
def test_joint0_torque_gives_tau_over_izz(robot_cfg, q, payload):
    """Constant tau0 (gravity held on joints 1, 2): alpha0 = tau0 / Izz(q) within 0.5 %."""
    tau0, n = 10.0, 100
    with Plant(robot_cfg, payload_kg=payload, home=q) as pl:
        g = gravity_torque(arm(payload), q)
        for _ in range(n):
            pl.step([tau0, g[1], g[2]])
        alpha = pl.joint_velocities()[0] / pl.sim_time_s
        expected = tau0 / izz_joint0(arm(payload), q)
        assert alpha == pytest.approx(expected, rel=5e-3), (alpha, expected)
        assert np.abs(pl.joint_positions()[1:] - q[1:]).max() < 1e-3


def test_torque_clamped_to_effort_limit(robot_cfg):
    q = [0.0, 0.0, 0.0]
    with Plant(robot_cfg, home=q) as pl:
        g = gravity_torque(arm(), q)
        pl.step([1e6, g[1], g[2]])
        assert pl.applied_torques[0] == 3000.0
        pl.step([float("nan"), g[1], g[2]])
        assert pl.applied_torques[0] == 0.0


def test_brake_holds_and_ignores_torque(robot_cfg):
    q = np.array([0.2, 0.0, 0.0])      # horizontal: the largest gravity load
    with Plant(robot_cfg, payload_kg=30.0, home=q) as pl:
        for _ in range(500):
            pl.step([500.0, 500.0, -500.0], brake=True)
        assert pl.braked
        assert np.abs(pl.joint_positions() - q).max() < 1e-4
        assert np.abs(pl.joint_velocities()).max() < 1e-3
        # Released: torques act again and gravity pulls (zero torque -> sag).
        for _ in range(100):
            pl.step([0, 0, 0])
        assert not pl.braked
        assert pl.joint_positions()[1] < q[1] - 0.01


def test_gui_refused_without_display(robot_cfg, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(PlantError, match="DISPLAY"):
        Plant(robot_cfg, gui=True)


def test_bad_arguments(robot_cfg):
    with pytest.raises(ValueError):
        Plant(robot_cfg, payload_kg=-1.0)
    with pytest.raises(ValueError):
        Plant(robot_cfg, home=[0.0, 1.0])


def test_stall_blocks_one_joint_and_survives_brake_cycles(robot_cfg):
    q = np.array([0.0, 0.0, 0.0])
    with Plant(robot_cfg, payload_kg=30.0, home=q) as pl:
        pl.set_stalled({1})
        for _ in range(100):
            pl.step([0, 3000.0, 0])          # full torque into the block
        assert abs(pl.joint_positions()[1]) < 1e-4
        assert pl.joint_positions()[2] < -0.01   # joint 2 is free: it sags
        for _ in range(50):
            pl.step([0, 0, 0], brake=True)
        for _ in range(50):
            pl.step([0, 0, 0])               # brake off: joint 1 still blocked
        assert abs(pl.joint_positions()[1]) < 1e-4
        pl.set_stalled(())
        for _ in range(100):
            pl.step([0, 0, 0])
        assert pl.joint_positions()[1] < -0.01
        with pytest.raises(ValueError):
            pl.set_stalled({3})


def test_encoder_codec_clamps_and_quantises():
    from armproto import dbc as protocol
    from sim_bridge.codec import PlantCodec

    import can

    def message(frame):          # the codec gives (arbitration id, payload)
        return can.Message(arbitration_id=frame[0], data=frame[1], is_extended_id=False)

    codec = PlantCodec(1)
    msg = message(codec.encoder(127, [5.0, -4.5, 0.123456]))
    name, s = protocol.decode(msg, 1)
    assert name == "ENCODER_FEEDBACK" and msg.arbitration_id == 0x11
    assert s["ENC_TICK"] == 127
    assert s["ENC_Q0"] == pytest.approx(3.99998474121) and s["ENC_Q1"] == -4.0
    assert s["ENC_Q2"] == pytest.approx(0.123456, abs=2 ** -17)
    name, s = protocol.decode(message(codec.ee(15, [1.23456, -0.5, 9.0])), 1)
    assert name == "PLANT_EE" and s["EE_SEQ"] == 15
    assert s["EE_X"] == pytest.approx(1.23456, abs=1e-5) and s["EE_Z"] == pytest.approx(5.24287)
