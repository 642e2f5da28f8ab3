"""The plant's URDF: armproto.urdf generates it from configs/robot.toml (the
host's tracer draws the same model); this module keeps the plant's names for it
and `python -m sim_bridge.urdf`, which prints it."""

from __future__ import annotations

from armproto.urdf import (BASE_SIZE_M, EE_BOX_SIZE_M, JOINT_NAMES, TIP_INERTIA_KGM2,  # noqa: F401
                           TIP_LINK, TIP_MASS_KG, VELOCITY_LIMIT_RAD_S, ArmParams, urdf_text)


def main(argv=None) -> int:
    """`python -m sim_bridge.urdf [--robot PATH] [--payload KG]`: print the URDF."""
    import argparse

    from armproto import config

    ap = argparse.ArgumentParser(prog="python -m sim_bridge.urdf", description=main.__doc__)
    ap.add_argument("--robot", help="robot config (default configs/robot.toml)")
    ap.add_argument("--payload", type=float, help="end-effector mass in kg")
    args = ap.parse_args(argv)
    print(urdf_text(ArmParams.from_config(config.robot(args.robot), args.payload)), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
