"""Run the real-SocketCAN test tier (``tests/vcan``) on a vcan0 interface.

Where the host kernel has vcan (or vcan0 exists), the tier runs here. Otherwise a
Debian kernel with the vcan module boots under QEMU (software emulation) through
virtme-ng, sharing this machine's root file system, and the same command runs inside
the guest in ``--mode host``, which writes its exit code to a file under ``build/vcan``
that the host reads back. One boot runs the whole tier.

Exit codes: 0 passed (or skipped outside CI, with the reason printed), 1 tests failed or
none was collected, 2 usage, 3 environment (vcan cannot be had in CI, the VM failed).
"""
from __future__ import annotations

import argparse
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import IO

from can_io.files import write_file
from tools import testtier
from tools.errors import UserError

CHANNEL = "vcan0"
REPO_ROOT = testtier.REPO_ROOT
TEST_DIR = "tests/vcan"
INSTALL_SCRIPT = REPO_ROOT / "tools" / "vcan" / "install.sh"
RUN_DIR_PARENT = REPO_ROOT / "build" / "vcan"
#: environment variable that makes the vcan fixtures fail instead of skip
REQUIRED_ENV = "LADDER_VCAN_REQUIRED"
ARPHRD_CAN = 280
IFF_UP = 0x1
EXIT_ENVIRONMENT = 3
SBIN_PATH = "/usr/local/sbin:/usr/sbin:/sbin"


class TierError(UserError):
    """The tier could not run (the VM failed, vcan0 cannot be set up); the message says why."""

    def __init__(self, message: str) -> None:
        super().__init__(message, exit_code=EXIT_ENVIRONMENT)


class VcanUnavailable(TierError):
    """This machine cannot have vcan (prerequisites missing): ``--mode auto`` skips outside CI."""


def tier_required(environ: dict[str, str] | None = None) -> bool:
    """True when the tier must run, not skip: in CI (CI=true) or under ``make test-vcan``."""
    return testtier.tier_required(REQUIRED_ENV, environ)


def interface_problem(channel: str = CHANNEL, sys_class_net: Path = Path("/sys/class/net")) -> str | None:
    """Why ``channel`` is not a usable CAN interface (missing, not CAN, down), or None if it is."""
    device = sys_class_net / channel
    if not device.exists():
        return f"network interface {channel} does not exist"
    if int((device / "type").read_text()) != ARPHRD_CAN:
        return f"network interface {channel} is not a CAN interface"
    if not int((device / "flags").read_text(), 16) & IFF_UP:
        return f"CAN interface {channel} is down (ip link set up {channel})"
    return None


def _run_quietly(*command: str) -> str | None:
    """Run a set-up command; return its error output when it fails, else None."""
    env = {**os.environ, "PATH": f"{os.environ.get('PATH', '')}:{SBIN_PATH}"}
    try:
        done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    except FileNotFoundError:
        return f"{command[0]} not found"
    return None if done.returncode == 0 else (done.stderr.strip() or f"exit {done.returncode}")


def ensure_host_vcan(channel: str = CHANNEL) -> str | None:
    """Create and bring up ``channel`` on this kernel if needed; return why it failed, or None."""
    if interface_problem(channel) is None:
        return None
    if not Path("/sys/class/net", channel).exists():
        _run_quietly("modprobe", "vcan")  # vcan may be built in: the next step tells
        error = _run_quietly("ip", "link", "add", "dev", channel, "type", "vcan")
        if error:
            return f"cannot create {channel} (ip link add dev {channel} type vcan: {error})"
    error = _run_quietly("ip", "link", "set", "up", channel)
    if error:
        return f"cannot bring {channel} up ({error})"
    return interface_problem(channel)


def install(mode: str) -> None:
    """Run the idempotent installer (``tools/vcan/install.sh host|vm``)."""
    done = subprocess.run(["bash", str(INSTALL_SCRIPT), mode], check=False)
    if done.returncode != 0:
        raise VcanUnavailable(f"installing the {mode} prerequisites failed (see the message above)")


def _version_key(text: str) -> tuple[int, ...]:
    return tuple(int(number) for number in re.findall(r"\d+", text))


def find_vcan_kernel(boot_dir: Path = Path("/boot"), modules_dir: Path = Path("/lib/modules")) -> Path:
    """Newest ``vmlinuz-VERSION`` in ``boot_dir`` whose modules include vcan."""
    candidates = [
        image
        for image in boot_dir.glob("vmlinuz-*")
        if any((modules_dir / image.name.removeprefix("vmlinuz-")).glob("kernel/drivers/net/can/vcan.ko*"))
    ]
    if not candidates:
        raise VcanUnavailable(
            f"no kernel in {boot_dir} has the vcan module under {modules_dir}: "
            "run 'tools/vcan/install.sh vm' (installs linux-image-amd64)"
        )
    return max(candidates, key=lambda image: _version_key(image.name))


def pytest_verdict(pytest_exit: int) -> int:
    """The tier's exit code for pytest's: nothing collected (5) is a failure."""
    hint = "a tier test must use the vcan0 (or vcan_channel) fixture or be marked @pytest.mark.vcan"
    return testtier.pytest_verdict("vcan", TEST_DIR, pytest_exit, hint)


def run_pytest_here(pytest_args: list[str]) -> int:
    """Run the vcan tests in this kernel (vcan0 must be up); return pytest's exit code."""
    return testtier.run_pytest("vcan", TEST_DIR, REQUIRED_ENV, pytest_args)


def guest_command(report_file: Path, pytest_args: list[str]) -> str:
    """Shell command that the VM runs: this module in host mode, reporting to ``report_file``."""
    guest_path = f"{Path(sys.executable).parent}:{os.environ.get('PATH', '')}:{SBIN_PATH}"
    inner = [sys.executable, "-m", "tools.vcan", "--mode", "host", "--report-to", str(report_file), "--", *pytest_args]
    return f"cd {shlex.quote(str(REPO_ROOT))} && PATH={shlex.quote(guest_path)} {shlex.join(inner)}"


def vm_command(vng: Path, kernel: Path, cpus: int, memory: str, guest: str) -> list[str]:
    """virtme-ng command line: software emulation, the repository writable in the guest."""
    return [
        str(vng), "--disable-kvm", "--run", str(kernel), "--cpus", str(cpus), "--memory", memory,
        "--rwdir", str(REPO_ROOT), "--", guest,
    ]  # fmt: skip


def run_in_vm(command: list[str], report_file: Path, timeout_s: float) -> int:
    """Boot the VM, wait at most ``timeout_s``, and return the exit code the guest reported.

    The console is relayed through a pipe (QEMU reopens its standard output, which would
    truncate a log file it was redirected to). The VM runs in its own process group,
    killed on a time-out or an interrupt, so no QEMU is left behind.
    """
    venv_bin = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{venv_bin}:{os.environ.get('PATH', '')}"}  # vng calls virtme-run
    process = subprocess.Popen(
        command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
        start_new_session=True,
    )  # fmt: skip
    relay = threading.Thread(target=_relay_to_stdout, args=(process.stdout,), daemon=True)
    relay.start()
    try:
        vm_exit = process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise TierError(
            f"the VM did not finish within {timeout_s:.0f} s and was stopped; "
            "raise --timeout, or see docs/vcan.md (troubleshooting)"
        ) from None
    finally:
        _kill_group(process)
        relay.join(timeout=5)
    try:
        return int(report_file.read_text())
    except (OSError, ValueError):
        raise TierError(
            f"the VM exited (code {vm_exit}) without reporting the tier's exit code to {report_file}: "
            "the boot or the guest's set-up failed, the console output above says why"
        ) from None


def _relay_to_stdout(stream: IO[bytes]) -> None:
    for chunk in iter(lambda: stream.read1(65536), b""):
        sys.stdout.buffer.write(chunk)
        sys.stdout.buffer.flush()
    stream.close()


def _kill_group(process: subprocess.Popen) -> None:
    """Stop what is left of the VM's process group: SIGTERM, then SIGKILL."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass


def _tier_in_vm(args: argparse.Namespace, kernel: Path) -> int:
    vng = Path(sys.executable).parent / "vng"
    RUN_DIR_PARENT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="run-", dir=RUN_DIR_PARENT) as run_dir:
        report_file = Path(run_dir) / "exit-code"
        command = vm_command(vng, kernel, args.cpus, args.memory, guest_command(report_file, args.pytest_args))
        print(f"test-vcan: booting {kernel.name} under QEMU (software emulation, {args.cpus} CPU):", flush=True)
        print(f"test-vcan: {shlex.join(command)}", flush=True)
        started = time.monotonic()
        exit_code = run_in_vm(command, report_file, args.timeout)
    print(f"test-vcan: VM run (boot + tier) took {time.monotonic() - started:.1f} s", flush=True)
    return exit_code


def run_tier(args: argparse.Namespace) -> int:
    """Run the tier as ``args.mode`` asks; return the exit code."""
    try:
        if args.mode != "vm":
            install("host")
            problem = ensure_host_vcan()
            if problem is None:
                return pytest_verdict(run_pytest_here(args.pytest_args))
            if args.mode == "host":
                raise TierError(f"{problem}; see docs/vcan.md for a host with CAN")
            print(f"test-vcan: {problem} on this kernel; running the tier in a VM", flush=True)
        install("vm")
        kernel = find_vcan_kernel()
    except VcanUnavailable as error:
        if args.mode != "auto":
            raise
        if tier_required():
            raise VcanUnavailable(
                f"the vcan tier must run here (CI=true or {REQUIRED_ENV}=1), but vcan cannot be had: {error}"
            ) from None
        print(f"test-vcan: SKIPPED (vcan cannot be had here): {error}", file=sys.stderr)
        return 0
    return _tier_in_vm(args, kernel)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m tools.vcan", description=__doc__.split("\n\n")[0])
    parser.add_argument("--mode", choices=("auto", "host", "vm"), default="auto",
                        help="auto: this kernel if it can have vcan0, else a VM (default); host: this kernel only; "
                             "vm: always a VM")  # fmt: skip
    parser.add_argument("--cpus", type=int, default=1, help="VM CPUs (default 1: boots faster than 2 under emulation)")
    parser.add_argument("--memory", default="2G", help="VM memory (default 2G)")
    parser.add_argument("--timeout", type=float, default=2400.0, help="seconds before the VM is stopped (default 2400)")
    parser.add_argument("--report-to", type=Path, help=argparse.SUPPRESS)  # the guest's side of a VM run
    parser.add_argument("pytest_args", nargs=argparse.REMAINDER, help="after '--': extra pytest arguments")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.pytest_args[:1] == ["--"]:
        args.pytest_args = args.pytest_args[1:]
    if args.cpus < 1:
        build_parser().error(f"--cpus must be at least 1 (got {args.cpus})")
    if args.report_to is not None:  # in the VM: how long the boot took
        print(f"test-vcan: guest kernel up {Path('/proc/uptime').read_text().split()[0]} s", flush=True)
    try:
        exit_code = run_tier(args)
    except UserError as error:
        print(f"test-vcan: error: {error}", file=sys.stderr)
        exit_code = error.exit_code
    except KeyboardInterrupt:
        print("test-vcan: interrupted", file=sys.stderr)
        exit_code = 130
    if args.report_to is not None:
        write_file(args.report_to, f"{exit_code}\n")
    return exit_code
