"""vcan anywhere: run a command inside a tiny QEMU VM whose kernel has SocketCAN and ``vcan0``.

The host kernel here has no CAN support, so the vcan suite boots Debian's stock amd64 kernel under
QEMU/TCG (no KVM needed) with a busybox initramfs. The guest sees the host file system read-only
(9p, with a throw-away tmpfs overlay on top), the project directory read-write at the same path,
and ``vcan0`` already up when the command starts. The command's stdout and stderr stream back
separately (virtio serial ports, not ttys) and its exit status is the runner's exit status.

Usage (through the ``hil/vcan-vm`` wrapper)::

    hil/vcan-vm setup                       # once; idempotent, needs apt access the first time
    hil/vcan-vm run [--timeout S] [--rw DIR]... [-e VAR=VAL]... -- CMD ARGS...
    hil/vcan-vm run -c 'shell string'

Exit status of ``run``: the command's own status; 124 on timeout; 125 when the guest failed
(kernel panic, init failure, QEMU error) with the tail of the guest console on stderr;
130/143 when interrupted. Facts behind every choice: ``/work/shared/notes/vcan-vm.md``
(``../shared/`` beside the checkout).

Only the standard library is used (this runs before any venv exists on a CI machine).
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import io
import lzma
import os
import re
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
VM_DIR = Path(os.environ.get("VCAN_VM_DIR", str(HERE / ".vm"))).resolve()

# Modules the guest needs: virtio transport + console, 9p, overlay, CAN (python-can's socketcan
# needs can + can-raw; can-bcm for send_periodic; the rest is cheap to preload).
WANTED_MODULES = (
    "virtio_pci",
    "virtio_console",
    "9pnet_virtio",
    "9p",
    "overlay",
    "vcan",
    "vxcan",
    "can-raw",
    "can-bcm",
    "can-gw",
    "can-isotp",
    "can-j1939",
)
REQUIRED_CONFIG = ("CONFIG_CAN_VCAN", "CONFIG_CAN_RAW", "CONFIG_CAN_BCM", "CONFIG_9P_FS", "CONFIG_PVH")
# Environment handed to the guest command when set on the host.
PASS_ENV = (
    "PATH",
    "LANG",
    "LC_ALL",
    "TERM",
    "HOME",
    "USER",
    "LOGNAME",
    "CI",
    "VIRTUAL_ENV",
    "PYTHONPATH",
    "PYTHONHASHSEED",
    "PYTHONDONTWRITEBYTECODE",
)
APPEND = "console=ttyS0 quiet loglevel=4 panic=-1 mitigations=off tsc=reliable"
NINEP = "trans=virtio,version=9p2000.L,msize=512000"
STAMP_VERSION = "1"
EXIT_TIMEOUT = 124
EXIT_GUEST_FAILED = 125

# PID 1 of the guest (busybox sh). Mounts, vcan set-up, runs /ctl/cmd chrooted into the host fs.
INIT_SCRIPT = r"""#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
say() { echo "vcan-vm: $*" > /dev/ttyS0; }
die() { say "init failed: $*"; poweroff -f; }
while read -r m; do insmod "/mods/$m.ko" || die "insmod $m"; done < /mods/order
NINEP='@NINEP@'
mount -t 9p -o "$NINEP,cache=none" vmctl /ctl || die "mount control share"
. /ctl/config
mount -t 9p -o "ro,$NINEP,cache=$ROOT_CACHE" hostroot /lower || die "mount host root"
r=/newroot
mount -t tmpfs -o mode=0755 tmpfs /upper && mkdir -p /upper/u /upper/w
mount -t overlay -o lowerdir=/lower,upperdir=/upper/u,workdir=/upper/w overlay $r || die "overlay"
mount -t proc proc $r/proc
mount -t sysfs sysfs $r/sys
mount -t devtmpfs devtmpfs $r/dev
mkdir -p $r/dev/pts $r/dev/shm
mount -t devpts -o newinstance,ptmxmode=0666 devpts $r/dev/pts
mount -t tmpfs -o mode=1777 tmpfs $r/dev/shm
for d in tmp var/tmp; do mkdir -p $r/$d; mount -t tmpfs -o mode=1777 tmpfs $r/$d; done
mkdir -p $r/run && mount -t tmpfs -o mode=0755 tmpfs $r/run
kver=$(uname -r)
if mkdir -p $r/lib/modules 2>/dev/null && mount -t tmpfs tmpfs $r/lib/modules; then
  mkdir -p $r/lib/modules/$kver && mount -o bind "/lower$MODDIR" $r/lib/modules/$kver
fi
i=0
while IFS= read -r p; do
  [ -n "$p" ] || continue
  mkdir -p "$r$p" && mount -t 9p -o "$NINEP,cache=$RW_CACHE" "rw$i" "$r$p" || die "mount rw $p"
  i=$((i + 1))
done < /ctl/rw
mkdir -p $r/run/vm && mount -o bind /ctl $r/run/vm
ip link set lo up
for v in $VCANS; do
  ip link add dev "$v" type vcan && ip link set "$v" up || die "vcan $v"
done
OUT=/dev/null; ERR=/dev/null
for f in /sys/class/virtio-ports/*/name; do
  case "$(cat "$f")" in
    vm.stdout) OUT=/dev/$(basename "$(dirname "$f")") ;;
    vm.stderr) ERR=/dev/$(basename "$(dirname "$f")") ;;
  esac
done
sh=/bin/sh; [ -x $r/bin/bash ] && sh=/bin/bash
chroot $r $sh -c ". /run/vm/env; cd \"\$VM_CWD\" || exit 125; exec $sh /run/vm/cmd" \
  < /dev/null > "$OUT" 2> "$ERR"
rc=$?
sync
umount $r/run/vm 2>/dev/null
tac /proc/mounts | while read -r _ mnt fstype _; do
  [ "$fstype" = 9p ] && case "$mnt" in $r/*) umount "$mnt" 2>/dev/null ;; esac
done
echo "$rc" > /ctl/rc
sync
umount /ctl
say "VM-EXIT:$rc"
poweroff -f
""".replace("@NINEP@", NINEP)


class VmError(Exception):
    """Set-up or start-up of the VM failed; the message says what and how to fix it."""


def log(message: str) -> None:
    if not os.environ.get("VCAN_VM_QUIET"):
        print(f"vcan-vm: {message}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------
# setup


def _privileged(cmd: list[str]) -> list[str]:
    if os.geteuid() == 0:
        return cmd
    if shutil.which("sudo"):
        return ["sudo", *cmd]
    raise VmError(f"need root for: {shlex.join(cmd)} (run it yourself, then retry)")


def _run(cmd: list[str], cwd: Path | None = None) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise VmError(f"{shlex.join(cmd)} failed ({proc.returncode}):\n{proc.stderr.strip()}")
    return proc.stdout


def ensure_qemu() -> None:
    """Install qemu-system-x86 through apt when the binary or its qboot ROM is missing.

    Raises:
        VmError: apt is unavailable or the installation failed.
    """
    if shutil.which("qemu-system-x86_64") and Path("/usr/share/qemu/qboot.rom").exists():
        return
    if not shutil.which("apt-get"):
        raise VmError("qemu-system-x86_64 is missing and apt-get is not available: install QEMU")
    log("installing qemu-system-x86 (apt)")
    install = _privileged(["apt-get", "install", "-y", "--no-install-recommends", "qemu-system-x86"])
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    if subprocess.run(install, env=env, check=False).returncode != 0:
        subprocess.run(_privileged(["apt-get", "update"]), env=env, check=False)
        if subprocess.run(install, env=env, check=False).returncode != 0:
            raise VmError("apt-get install qemu-system-x86 failed")


def _apt_kernel_package() -> str | None:
    if not shutil.which("apt-cache"):
        return None
    proc = subprocess.run(
        ["apt-cache", "depends", f"linux-image-{os.environ.get('VCAN_VM_FLAVOUR', 'amd64')}"],
        capture_output=True,
        text=True,
        check=False,
    )
    found = re.search(r"^\s*Depends:\s*(linux-image-\d\S*)", proc.stdout, re.MULTILINE)
    return found.group(1) if found else None


def resolve_kernel_package(cached: str | None) -> str:
    """Name of the versioned kernel package, e.g. ``linux-image-6.1.0-58-amd64``.

    Resolved through the metapackage because versioned ABI packages leave the mirror after the
    next point release; falls back to the cached one when apt knows nothing (no lists, offline).

    Raises:
        VmError: neither apt nor the cache knows a kernel package.
    """
    if os.environ.get("VCAN_VM_KPKG"):
        return os.environ["VCAN_VM_KPKG"]
    kpkg = _apt_kernel_package()
    if kpkg is None and cached is None and shutil.which("apt-get"):
        log("apt knows no linux-image-amd64: running apt-get update")
        subprocess.run(_privileged(["apt-get", "update"]), check=False)
        kpkg = _apt_kernel_package()
    kpkg = kpkg or cached
    if kpkg is None:
        raise VmError("cannot resolve the kernel package (apt-cache depends linux-image-amd64)")
    return kpkg


def _download(packages: Iterable[str], debs: Path) -> dict[str, Path]:
    debs.mkdir(parents=True, exist_ok=True)
    found: dict[str, Path] = {}
    missing = []
    for pkg in packages:
        hits = sorted(debs.glob(f"{pkg}_*.deb"))
        if hits:
            found[pkg] = hits[-1]
        else:
            missing.append(pkg)
    if missing:
        log(f"downloading {' '.join(missing)}")
        proc = subprocess.run(
            ["apt-get", "download", *missing], check=False, cwd=debs, capture_output=True, text=True
        )
        if proc.returncode != 0:
            subprocess.run(_privileged(["apt-get", "update"]), check=False, capture_output=True)
            _run(["apt-get", "download", *missing], cwd=debs)
        for pkg in missing:
            hits = sorted(debs.glob(f"{pkg}_*.deb"))
            if not hits:
                raise VmError(f"apt-get download {pkg} produced no .deb in {debs}")
            found[pkg] = hits[-1]
    return found


def _extract(deb: Path, dest: Path) -> None:
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    _run(["dpkg-deb", "-x", str(deb), str(dest)])


def _module_index(moddir: Path) -> dict[str, Path]:
    index: dict[str, Path] = {}
    for path in moddir.rglob("*.ko*"):
        name = path.name.split(".ko")[0].replace("-", "_")
        index[name] = path
    return index


def _module_bytes(path: Path) -> bytes:
    data = path.read_bytes()
    if path.name.endswith(".xz"):
        return lzma.decompress(data)
    if path.name.endswith(".zst"):
        raise VmError(f"zstd-compressed modules are not supported: {path}")
    return data


def _module_depends(data: bytes) -> list[str]:
    for field in data.split(b"\0"):
        if field.startswith(b"depends="):
            return [d for d in field[len(b"depends=") :].decode().split(",") if d]
    return []


def module_closure(moddir: Path, wanted: Sequence[str]) -> list[tuple[str, bytes]]:
    """Modules in load order (dependencies first) with their uncompressed contents.

    Raises:
        VmError: a wanted or depended-on module is not in the kernel package.
    """
    index = _module_index(moddir)
    order: list[tuple[str, bytes]] = []
    seen: set[str] = set()

    def visit(name: str) -> None:
        key = name.replace("-", "_")
        if key in seen:
            return
        seen.add(key)
        if key not in index:
            raise VmError(f"module {name} not found under {moddir}")
        data = _module_bytes(index[key])
        for dep in _module_depends(data):
            visit(dep)
        order.append((index[key].name.split(".ko")[0], data))

    for name in wanted:
        visit(name)
    return order


def extract_vmlinux(vmlinuz: Path) -> bytes:
    """Uncompressed ELF kernel from a Debian bzImage (XZ + x86 BCJ), bootable through PVH.

    Raises:
        VmError: no XZ stream or no ELF image inside.
    """
    data = vmlinuz.read_bytes()
    start = data.find(b"\xfd7zXZ\x00")
    while start >= 0:
        try:
            out = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(data[start:])
        except lzma.LZMAError:
            out = b""
        if out.startswith(b"\x7fELF"):
            return out
        start = data.find(b"\xfd7zXZ\x00", start + 1)
    raise VmError(f"no XZ-compressed ELF kernel inside {vmlinuz}")


def _cpio_entry(
    name: str, mode: int, data: bytes = b"", rdev: tuple[int, int] = (0, 0), ino: int = 0
) -> bytes:
    encoded = name.encode() + b"\0"
    fields = (ino, mode, 0, 0, 1, 0, len(data), 0, 0, rdev[0], rdev[1], len(encoded), 0)
    header = b"070701" + b"".join(f"{v:08x}".encode() for v in fields)
    out = header + encoded
    out += b"\0" * (-len(out) % 4)
    out += data + b"\0" * (-len(data) % 4)
    return out


def build_initramfs(busybox: bytes, modules: Sequence[tuple[str, bytes]]) -> bytes:
    """A gzip'd newc cpio archive: /init, /bin/busybox, /mods/*.ko + order, mount points."""
    entries: list[tuple[str, int, bytes, tuple[int, int]]] = []
    for d in ("bin", "dev", "proc", "sys", "lower", "upper", "newroot", "ctl", "mods", "tmp"):
        entries.append((d, stat.S_IFDIR | 0o755, b"", (0, 0)))
    # the kernel opens /dev/console for PID 1 before devtmpfs is mounted
    entries.append(("dev/console", stat.S_IFCHR | 0o600, b"", (5, 1)))
    entries.append(("init", stat.S_IFREG | 0o755, INIT_SCRIPT.encode(), (0, 0)))
    entries.append(("bin/busybox", stat.S_IFREG | 0o755, busybox, (0, 0)))
    for name, data in modules:
        entries.append((f"mods/{name}.ko", stat.S_IFREG | 0o644, data, (0, 0)))
    order = "".join(f"{name}\n" for name, _ in modules).encode()
    entries.append(("mods/order", stat.S_IFREG | 0o644, order, (0, 0)))
    raw = io.BytesIO()
    for ino, (name, mode, data, rdev) in enumerate(entries, start=1):
        raw.write(_cpio_entry(name, mode, data, rdev, ino))
    raw.write(_cpio_entry("TRAILER!!!", 0))
    return gzip.compress(raw.getvalue(), compresslevel=1, mtime=0)


def _stamp_text(kpkg: str) -> str:
    digest = hashlib.sha256(f"{STAMP_VERSION}\n{INIT_SCRIPT}\n{WANTED_MODULES}".encode()).hexdigest()
    return f"{kpkg}\n{digest[:16]}\n"


def setup(force: bool = False) -> None:
    """Install QEMU if missing and build the cached kernel + initramfs under ``hil/.vm``.

    Raises:
        VmError: a step failed (message names it).
    """
    ensure_qemu()
    stamp = VM_DIR / "stamp"
    cached = stamp.read_text().split("\n")[0] if stamp.exists() else None
    kpkg = resolve_kernel_package(cached)
    ready = all((VM_DIR / f).exists() for f in ("vmlinux", "initrd.gz", "kver"))
    if not force and ready and stamp.exists() and stamp.read_text() == _stamp_text(kpkg):
        log(f"up to date ({kpkg})")
        return
    t0 = time.monotonic()
    debs = _download([kpkg, "busybox-static"], VM_DIR / "debs")
    for old in (VM_DIR / "debs").glob("linux-image-*.deb"):
        if old != debs[kpkg]:
            old.unlink()
    _extract(debs[kpkg], VM_DIR / "kernel")
    _extract(debs["busybox-static"], VM_DIR / "busybox")
    configs = sorted((VM_DIR / "kernel/boot").glob("config-*"))
    if not configs:
        raise VmError(f"{debs[kpkg].name} has no boot/config-*")
    kver = configs[-1].name.removeprefix("config-")
    config_text = configs[-1].read_text()
    for option in REQUIRED_CONFIG:
        if not re.search(rf"^{option}=[ym]$", config_text, re.MULTILINE):
            raise VmError(f"{kpkg}: {option} is not enabled; use the generic amd64 flavour")
    moddir = VM_DIR / "kernel/lib/modules" / kver
    busybox = VM_DIR / "busybox/bin/busybox"
    depmod = ["depmod"] if shutil.which("depmod") else [str(busybox), "depmod"]
    # modules.dep lets modprobe work inside the guest; the runner itself uses insmod only
    if subprocess.run(
        [*depmod, "-b", str(VM_DIR / "kernel"), kver], check=False, capture_output=True
    ).returncode:
        log("depmod failed: modprobe will not work inside the guest (insmod still does)")
    modules = module_closure(moddir, WANTED_MODULES)
    (VM_DIR / "vmlinux").write_bytes(extract_vmlinux(VM_DIR / f"kernel/boot/vmlinuz-{kver}"))
    (VM_DIR / "initrd.gz").write_bytes(build_initramfs(busybox.read_bytes(), modules))
    (VM_DIR / "kver").write_text(kver + "\n")
    stamp.write_text(_stamp_text(kpkg))
    log(f"ready: {kpkg}, {len(modules)} modules, {time.monotonic() - t0:.1f} s")


# --------------------------------------------------------------------------------------------
# run


def _qemu_path(path: Path | str) -> str:
    return str(path).replace(",", ",,")


def _pump(fifo: Path, sink: io.BufferedWriter) -> None:
    with open(fifo, "rb", buffering=0) as src:
        while chunk := src.read(65536):
            sink.write(chunk)
            sink.flush()


def _release(fifo: Path) -> None:
    """Unblock a pump thread still waiting in open() because QEMU never opened the FIFO."""
    try:
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
    except OSError:
        return
    os.close(fd)


def _write_control(ctl: Path, args: argparse.Namespace, rw: list[Path]) -> None:
    kver = (VM_DIR / "kver").read_text().strip()
    moddir = VM_DIR / "kernel/lib/modules" / kver
    config = {
        "VCANS": " ".join(v for v in args.vcan.split(",") if v),
        "MODDIR": str(moddir),
        "ROOT_CACHE": os.environ.get("VCAN_VM_ROOT_CACHE", "loose"),
        "RW_CACHE": os.environ.get("VCAN_VM_RW_CACHE", "loose"),
    }
    (ctl / "config").write_text("".join(f"{k}={shlex.quote(v)}\n" for k, v in config.items()))
    (ctl / "rw").write_text("".join(f"{p}\n" for p in rw))
    env = {k: os.environ[k] for k in PASS_ENV if k in os.environ}
    env.setdefault("HOME", "/root")
    env.update(VM_CWD=os.getcwd(), VCAN_VM="1")
    for item in args.env:
        key, sep, value = item.partition("=")
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise VmError(f"-e expects VAR=VALUE, got {item!r}")
        env[key] = value
    (ctl / "env").write_text("".join(f"export {k}={shlex.quote(v)}\n" for k, v in env.items()))
    script = args.command_string if args.command_string is not None else "exec " + shlex.join(args.cmd)
    (ctl / "cmd").write_text(script + "\n")


def qemu_command(ctl: Path, rw: list[Path], mem: str, smp: int) -> list[str]:
    """The QEMU invocation: TCG, PVH boot of the extracted vmlinux, 9p shares, serial ports."""
    cmd = [
        "qemu-system-x86_64", "-bios", "/usr/share/qemu/qboot.rom", "-accel", "tcg,thread=multi",
        "-machine", "q35", "-cpu", "max", "-smp", str(smp), "-m", mem,
        "-nodefaults", "-no-user-config", "-display", "none", "-vga", "none", "-monitor", "none",
        "-net", "none", "-no-reboot",
        "-kernel", _qemu_path(VM_DIR / "vmlinux"), "-initrd", _qemu_path(VM_DIR / "initrd.gz"),
        "-append", os.environ.get("VCAN_VM_APPEND", APPEND),
        "-chardev", f"file,id=con,path={_qemu_path(ctl / 'console.log')}", "-serial", "chardev:con",
        "-device", "virtio-serial-pci",
        "-chardev", f"file,id=out,path={_qemu_path(ctl / 'stdout')}",
        "-device", "virtserialport,chardev=out,name=vm.stdout",
        "-chardev", f"file,id=err,path={_qemu_path(ctl / 'stderr')}",
        "-device", "virtserialport,chardev=err,name=vm.stderr",
        "-fsdev", "local,id=root,path=/,security_model=none,readonly=on,multidevs=remap",
        "-device", "virtio-9p-pci,fsdev=root,mount_tag=hostroot",
        "-fsdev", f"local,id=ctl,path={_qemu_path(ctl)},security_model=none",
        "-device", "virtio-9p-pci,fsdev=ctl,mount_tag=vmctl",
    ]  # fmt: skip
    for i, path in enumerate(rw):
        cmd += ["-fsdev", f"local,id=rw{i},path={_qemu_path(path)},security_model=none,multidevs=remap"]
        cmd += ["-device", f"virtio-9p-pci,fsdev=rw{i},mount_tag=rw{i}"]
    cmd += shlex.split(os.environ.get("VCAN_VM_QEMU_OPTS", ""))
    return cmd


def run(args: argparse.Namespace) -> int:
    """Boot the VM, run the command, return its exit status (124 timeout, 125 guest failure).

    Raises:
        VmError: the VM is not set up or an argument is wrong.
    """
    if not (VM_DIR / "vmlinux").exists():
        raise VmError(f"no VM in {VM_DIR}: run 'hil/vcan-vm setup' first")
    if args.command_string is None and not args.cmd:
        raise VmError("nothing to run: give -- CMD ARGS or -c 'shell string'")
    rw = [Path(p).resolve() for p in (args.rw or [os.getcwd()])]
    for path in rw:
        if not path.is_dir():
            raise VmError(f"--rw {path}: not a directory")
    ctl = Path(tempfile.mkdtemp(prefix="vcan-vm."))
    qemu: subprocess.Popen[bytes] | None = None
    interrupted: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        interrupted.append(signum)
        if qemu is not None:
            qemu.kill()

    old_handlers = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        _write_control(ctl, args, rw)
        pumps = []
        for name, sink in (("stdout", sys.stdout.buffer), ("stderr", sys.stderr.buffer)):
            os.mkfifo(ctl / name)
            pump = threading.Thread(target=_pump, args=(ctl / name, sink), daemon=True)
            pump.start()
            pumps.append((ctl / name, pump))
        cmd = qemu_command(ctl, rw, args.mem, args.smp)
        if os.environ.get("VCAN_VM_SHOW"):
            log(shlex.join(cmd))
        t0 = time.monotonic()
        qemu = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
        timed_out = False
        try:
            qemu.wait(timeout=args.timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            qemu.kill()
            qemu.wait()
        for fifo, pump in pumps:
            pump.join(timeout=0.2)
            if pump.is_alive():
                _release(fifo)
            pump.join(timeout=5)
        if args.console:
            shutil.copyfile(ctl / "console.log", args.console)
        if interrupted:
            return 128 + interrupted[0]
        if timed_out:
            log(f"timeout after {args.timeout:g} s")
            return EXIT_TIMEOUT
        rc_file = ctl / "rc"
        if rc_file.exists() and rc_file.read_text().strip().isdigit():
            if os.environ.get("VCAN_VM_VERBOSE"):
                log(f"guest exit {rc_file.read_text().strip()} after {time.monotonic() - t0:.1f} s")
            return int(rc_file.read_text().strip())
        tail = (ctl / "console.log").read_text(errors="replace").splitlines()[-40:]
        print(f"vcan-vm: guest failed (qemu exit {qemu.returncode}); console tail:", file=sys.stderr)
        print("\n".join(tail), file=sys.stderr)
        return EXIT_GUEST_FAILED
    finally:
        if qemu is not None and qemu.poll() is None:
            qemu.kill()
            qemu.wait()
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)
        shutil.rmtree(ctl, ignore_errors=True)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vcan-vm", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="action", required=True)
    p_setup = sub.add_parser("setup", help="install QEMU if needed; fetch and prepare kernel + initramfs")
    p_setup.add_argument("--force", action="store_true", help="rebuild even when the stamp matches")
    p_run = sub.add_parser("run", help="run a command inside the VM (vcan0 is up)")
    p_run.add_argument("--timeout", type=float, default=600.0, help="seconds before the VM is killed (124)")
    p_run.add_argument(
        "--rw", action="append", metavar="DIR", help="host dir mounted read-write (default $PWD)"
    )
    p_run.add_argument("--vcan", default="vcan0", help="comma-separated vcan interfaces to create")
    p_run.add_argument("--mem", default=os.environ.get("VCAN_VM_MEM", "2G"))
    p_run.add_argument("--smp", type=int, default=int(os.environ.get("VCAN_VM_SMP", "2")))
    p_run.add_argument("--console", metavar="FILE", help="copy the guest console log here")
    p_run.add_argument("-e", dest="env", action="append", default=[], metavar="VAR=VAL")
    p_run.add_argument("-c", dest="command_string", metavar="STRING", help="shell string to run instead")
    p_run.add_argument("cmd", nargs="*", help="command and arguments (after --)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.action == "setup":
            setup(force=args.force)
            return 0
        return run(args)
    except VmError as exc:
        print(f"vcan-vm: {exc}", file=sys.stderr)
        return EXIT_GUEST_FAILED if args.action == "run" else 1


if __name__ == "__main__":
    sys.exit(main())
