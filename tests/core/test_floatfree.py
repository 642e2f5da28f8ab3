"""firmware/core is float-free: scripts/check_floatfree.sh (what `make
floatfree` runs) on x86-64 (-mgeneral-regs-only + nm), for Cortex-M4 (soft
float ABI) and on the linked M4 image (build/m4/armfw-m4.elf: no soft-float
helper or libm symbol in the ELF); and the Cortex-M4 build of the kinematics
(build/arm/arm_kin_check, made by `make test`) gives the host build's results
bit for bit."""

import os
import shutil
import subprocess

import pytest

from helpers import ROOT, built

pytestmark = pytest.mark.unit

SCRIPT = ROOT / "scripts" / "check_floatfree.sh"
ARM_CC = os.environ.get("ARM_CC", "arm-none-eabi-gcc")     # as the script reads it
needs_arm = pytest.mark.skipif(shutil.which(ARM_CC) is None,
                               reason="arm-none-eabi-gcc not installed (apt-get install "
                                      "gcc-arm-none-eabi): the Cortex-M half of the check needs it")


def _run(tmp_path, **env):
    r = subprocess.run([str(SCRIPT)], cwd=ROOT, capture_output=True, text=True,
                       env=dict(os.environ, OUT=str(tmp_path / "out"), **env))
    print(r.stdout)
    x86, _, arm = r.stdout.partition("== Cortex-M4")
    return r, x86, arm


def _sources():
    # every source of the core, the wire glue (proto.c) included
    return sorted((ROOT / "firmware" / "core" / "src").glob("*.c"))


def test_core_is_float_free_on_x86(tmp_path):
    """The x86-64 half needs only gcc and nm: it runs wherever the suite does
    (exit 3 means it passed and the Cortex-M compiler is missing)."""
    r, x86, _ = _run(tmp_path)
    assert r.returncode in ((0,) if shutil.which(ARM_CC) else (3,)), r.stdout + r.stderr
    assert f"ok: {len(_sources())} sources" in x86 and "FLOAT" not in x86


@needs_arm
def test_core_is_float_free_for_cortex_m4(tmp_path):
    r, _, arm = _run(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"ok: {len(_sources())} sources" in arm and "(TOTALS)" in arm


def _double_comparison(tmp_path) -> str:
    """The negative control's source: a comparison of double parameters
    compiles under -mgeneral-regs-only (it becomes a __gedf2 call)."""
    src = tmp_path / "bad.c"
    src.write_text("int fw_bad(double a, double b) { return a >= b; }\n")
    return str(src)


def test_x86_check_catches_a_double_comparison(tmp_path):
    """The negative control, caught by the x86 half."""
    r, x86, _ = _run(tmp_path, SRCS=_double_comparison(tmp_path))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "__gedf2" in x86


@needs_arm
def test_cortex_m4_check_catches_a_double_comparison(tmp_path):
    r, _, arm = _run(tmp_path, SRCS=_double_comparison(tmp_path))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "__aeabi_dcmpge" in arm


def _image_section(stdout: str) -> str:
    return stdout.partition("== Cortex-M4 image")[2]


#: The image tests check the ELF; one small clean source keeps the script's
#: per-object halves (tested above) short.
_ONE_SOURCE = str(ROOT / "firmware" / "core" / "src" / "assert.c")


@needs_arm
def test_m4_image_is_float_free(tmp_path):
    """The linked image (what runs under QEMU): no __aeabi_f*/d* helper, no
    generic soft-float helper, no libm function among its symbols."""
    elf = built("m4/armfw-m4.elf", "make test-builds links it (mk/m4.mk)")
    r, _, _ = _run(tmp_path, M4_ELF=str(elf), SRCS=_ONE_SOURCE)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"ok: {elf}" in _image_section(r.stdout)


@needs_arm
def test_m4_image_check_catches_a_float_helper(tmp_path):
    """The negative control: an ELF that links libgcc's double comparison."""
    elf = tmp_path / "bad.elf"
    subprocess.run([ARM_CC, "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft", "-nostdlib",
                    "-Wl,-e,fw_bad", "-o", str(elf), _double_comparison(tmp_path), "-lgcc"],
                   check=True)
    r, _, _ = _run(tmp_path, M4_ELF=str(elf), SRCS=_ONE_SOURCE)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "__aeabi_dcmpge" in _image_section(r.stdout)


@needs_arm
def test_m4_image_check_fails_on_a_missing_elf(tmp_path):
    r, _, _ = _run(tmp_path, M4_ELF=str(tmp_path / "none.elf"), SRCS=_ONE_SOURCE)
    assert r.returncode == 2 and "MISSING" in r.stdout


needs_qemu = pytest.mark.skipif(shutil.which("qemu-arm") is None or shutil.which("arm-none-eabi-gcc") is None,
                                reason="qemu-arm (qemu-user) and arm-none-eabi-gcc are needed to run "
                                       "the Cortex-M4 build of the kinematics")


def _lcg(state, lo, span):
    state[0] = (state[0] * 1664525 + 1013904223) & 0xFFFFFFFF
    return lo + state[0] % span


@needs_qemu
def test_arm_build_is_bit_identical(tmp_path, fwcore_lib):
    """The core compiled for Cortex-M4 (Thumb-2, soft float ABI) and run under
    qemu-arm gives bit-identical FK, Jacobian and IK to the x86-64 build."""
    import ctypes as C

    from armhil import fwcore

    exe = built("arm/arm_kin_check", "arm-none-eabi-gcc builds it")
    run = subprocess.run(["qemu-arm", str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == 500

    lib = fwcore_lib
    cfg = fwcore._Cfg()
    for j in range(3):
        cfg.l_m_q24[j] = 1 << 24
        cfg.q_min_rad_q28[j] = -843287672
        cfg.q_max_rad_q28[j] = 843287672
    cfg.z_min_m_q24 = -(1 << 23)      # as arm_kin_check.c: -0.5 m, which elbows can be below
    cfg.shell_tol_m_q24 = 1678        # 0.1 mm
    PI, ONE = 843314857, 1 << 24
    st = [12345]
    kinds = set()
    for line in lines:
        q = (C.c_int32 * 3)()
        t = (C.c_int32 * 3)()
        for j in range(3):
            q[j] = _lcg(st, -PI, 2 * PI)
            t[j] = _lcg(st, -2 * ONE, 4 * ONE)
        t[2] += ONE
        p = (C.c_int32 * 3)()
        J = ((C.c_int32 * 3) * 3)()
        s = fwcore._Solutions()
        lib.fw_kin_fk(C.byref(cfg), q, p)
        lib.fw_kin_jacobian(C.byref(cfg), q, J)
        r = lib.fw_kin_ik(C.byref(cfg), t, 0, C.byref(s))
        want = [r, *p, *[J[i][k] for i in range(3) for k in range(3)]]
        for i in range(4):
            want += [*s.q_rad_q28[i], int(s.within_limits[i]), int(s.clears_floor[i])]
        assert [int(v) for v in line.split()] == want
        kinds.add(r)
    # reachable, unreachable and floor-refused targets were all compared
    assert {0, 1, 4} <= kinds
