"""Unit tests of the VM runner's pure parts (hil/vcan_vm.py): no QEMU, no download, no CAN.

These run on every host with the main suite (they are not marked ``vcan``). Booting the VM is
covered by every test that ``hil/run-vcan-tests`` runs inside it.
"""

from __future__ import annotations

import argparse
import gzip
import lzma
import stat
from pathlib import Path

import pytest

from hil import vcan_vm


def _parse_newc(archive: bytes) -> list[tuple[str, int, int, int, bytes]]:
    """(name, mode, rdevmajor, rdevminor, data) of each entry of a newc cpio archive."""
    raw = gzip.decompress(archive)
    entries = []
    pos = 0
    while True:
        assert raw[pos : pos + 6] == b"070701", f"bad magic at {pos}"
        fields = [int(raw[pos + 6 + 8 * i : pos + 14 + 8 * i], 16) for i in range(13)]
        mode, filesize, rmaj, rmin, namesize = fields[1], fields[6], fields[9], fields[10], fields[11]
        pos += 110
        name = raw[pos : pos + namesize - 1].decode()
        pos += namesize + (-(110 + namesize) % 4)
        data = raw[pos : pos + filesize]
        pos += filesize + (-filesize % 4)
        entries.append((name, mode, rmaj, rmin, data))
        if name == "TRAILER!!!":
            assert raw[pos:] == b""
            return entries


def test_initramfs_holds_init_busybox_modules_in_order_and_a_console() -> None:
    archive = vcan_vm.build_initramfs(b"BUSYBOX", [("virtio", b"k1"), ("can-raw", b"k22")])
    entries = {name: (mode, rmaj, rmin, data) for name, mode, rmaj, rmin, data in _parse_newc(archive)}
    assert entries["init"][3] == vcan_vm.INIT_SCRIPT.encode()
    assert entries["init"][0] == stat.S_IFREG | 0o755
    assert entries["bin/busybox"][3] == b"BUSYBOX"
    assert entries["mods/virtio.ko"][3] == b"k1" and entries["mods/can-raw.ko"][3] == b"k22"
    assert entries["mods/order"][3] == b"virtio\ncan-raw\n"
    console = entries["dev/console"]
    assert stat.S_ISCHR(console[0]) and console[1:3] == (5, 1)
    for mount_point in ("proc", "sys", "dev", "lower", "upper", "newroot", "ctl"):
        assert stat.S_ISDIR(entries[mount_point][0]), mount_point


def _fake_module(path: Path, depends: str, compress: bool = False) -> None:
    body = b"\x7fELF....\0license=GPL\0depends=" + depends.encode() + b"\0vermagic=6.1\0"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(lzma.compress(body) if compress else body)


def test_module_closure_loads_dependencies_first_and_reads_xz_modules(tmp_path: Path) -> None:
    _fake_module(tmp_path / "net/can/can-raw.ko", "can")
    _fake_module(tmp_path / "net/can/can.ko", "")
    _fake_module(tmp_path / "drivers/net/can/vcan.ko.xz", "can-dev", compress=True)
    _fake_module(tmp_path / "drivers/net/can/dev/can-dev.ko", "")
    order = vcan_vm.module_closure(tmp_path, ["vcan", "can_raw"])  # '-' and '_' are the same name
    assert [name for name, _ in order] == ["can-dev", "vcan", "can", "can-raw"]
    assert all(data.startswith(b"\x7fELF") for _, data in order)  # the .xz one is decompressed


def test_module_closure_names_a_missing_module(tmp_path: Path) -> None:
    _fake_module(tmp_path / "vcan.ko", "can-dev")
    with pytest.raises(vcan_vm.VmError, match="can-dev not found"):
        vcan_vm.module_closure(tmp_path, ["vcan"])


def test_vmlinux_is_the_elf_inside_the_xz_stream(tmp_path: Path) -> None:
    elf = b"\x7fELF" + bytes(range(256)) * 64
    image = tmp_path / "vmlinuz"
    # a decoy XZ stream that is not a kernel comes first, as setup code does in a bzImage
    decoy = lzma.compress(b"not a kernel", format=lzma.FORMAT_XZ)
    image.write_bytes(b"MZ setup" + decoy + b"\0" * 16 + lzma.compress(elf, format=lzma.FORMAT_XZ) + b"tail")
    assert vcan_vm.extract_vmlinux(image) == elf
    image.write_bytes(b"MZ no payload")
    with pytest.raises(vcan_vm.VmError, match="no XZ-compressed ELF"):
        vcan_vm.extract_vmlinux(image)


def _run_args(*argv: str) -> argparse.Namespace:
    return vcan_vm.build_parser().parse_args(["run", *argv])


def test_control_files_quote_the_command_and_the_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    vm_dir = tmp_path / "vm"
    vm_dir.mkdir()
    (vm_dir / "kver").write_text("6.1.0-58-amd64\n")
    monkeypatch.setattr(vcan_vm, "VM_DIR", vm_dir)
    ctl = tmp_path / "ctl"
    ctl.mkdir()
    rw = [tmp_path / "dir with space"]
    args = _run_args("--vcan", "vcan0,vcan1", "-e", "GREETING=it's $HOME", "--", "echo", "a b", "$x")
    vcan_vm._write_control(ctl, args, rw)
    assert (ctl / "cmd").read_text() == "exec echo 'a b' '$x'\n"
    assert "export GREETING='it'\"'\"'s $HOME'\n" in (ctl / "env").read_text()
    assert "export VCAN_VM=1\n" in (ctl / "env").read_text()
    assert (ctl / "rw").read_text() == f"{rw[0]}\n"
    config = (ctl / "config").read_text()
    assert "VCANS='vcan0 vcan1'\n" in config
    assert f"MODDIR={vm_dir}/kernel/lib/modules/6.1.0-58-amd64\n" in config
    with pytest.raises(vcan_vm.VmError, match="VAR=VALUE"):
        vcan_vm._write_control(ctl, _run_args("-e", "no-equals", "--", "true"), rw)


def test_qemu_command_doubles_commas_in_shared_paths(tmp_path: Path) -> None:
    cmd = vcan_vm.qemu_command(tmp_path / "c,tl", [Path("/work/a,b")], "1G", 1)
    joined = " ".join(cmd)
    assert "path=/work/a,,b," in joined and f"path={tmp_path}/c,,tl," in joined
    assert cmd[cmd.index("-m") + 1] == "1G" and cmd[cmd.index("-smp") + 1] == "1"
    assert "mount_tag=rw0" in joined and "-no-reboot" in cmd
