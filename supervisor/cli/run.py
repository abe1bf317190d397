"""``gesture-supervisor run --config FILE --source SPEC``: the daemon.

Sources: ``scenario:PATH`` (the ``simulate`` format), ``evidence-log:PATH`` (JSON lines, see
:mod:`supervisor.runtime.sources`), ``camera`` (``perception.source`` from the config),
``camera:SPEC`` (a camera index, video file, stream URL or image folder), or one of the frame
source spellings ``video:PATH``, ``images:DIR``, ``stream:URL``, ``gst:PIPELINE``.

The bus comes from the ``can:`` section; ``--interface``/``--channel``/``--bus-log`` override it.
``--simulated-drives`` runs the two simulated drives of ``demo`` in this process on a private
``virtual`` bus instead (no CAN hardware): the real daemon, socket, journal and metrics, a
simulated base.
Exit codes: 0 clean stop (SIGTERM/SIGINT or a finished source), 1 runtime failure (bus cannot
be opened, error inside the loop), 2 bad input (config, source file, arguments).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.cli._help import add_command
from supervisor.errors import BusOpenError, ConfigError, DaemonStartError, SupervisorError

if TYPE_CHECKING:
    from supervisor.config.schema import SupervisorConfig
    from supervisor.daemon.control_socket import PeerCredentials
    from supervisor.daemon.services import DaemonServices
    from supervisor.recording.wiring import Recording
    from supervisor.runtime.control_loop import Clock, ControlLoop
    from supervisor.runtime.evidence import EvidenceSource
    from supervisor.runtime.startup_signals import StartupSignals

log = logging.getLogger("supervisor.cli.run")

EXIT_BAD_INPUT = 2
# --source kinds that run the camera pipeline (the rest are evidence sources: scenario, evidence-log)
_FRAME_KINDS = frozenset({"camera", "video", "images", "stream", "gst"})


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "run", "run the supervisor daemon: source -> core -> CAN drives",
        examples=[
            "gesture-supervisor run --source video:hand.mp4 --simulated-drives   # no CAN hardware",
            "gesture-supervisor run --source camera:0 --simulated-drives         # your webcam",
            "gesture-supervisor run --config /etc/gesture-supervisor/config.yaml --source camera:0",
            "gesture-supervisor run --source scenario:config/scenarios/demo.yaml --interface socketcan "
            "--channel vcan0",
        ],
        exit_codes={0: "clean stop (SIGTERM/SIGINT, or a finished source)",
                    1: "runtime failure (bus cannot be opened, error inside the loop)",
                    2: "bad input (config, source, models, arguments)"},
        notes="The daemon boots latched (cause startup): reset it with `gesture-supervisor reset`.",
    )  # fmt: skip
    parser.add_argument(
        "--config", metavar="FILE", default=None, help="configuration (default: config/default.yaml)"
    )
    parser.add_argument(
        "--source", metavar="SPEC", required=True,
        help="scenario:PATH | evidence-log:PATH | camera[:SPEC] | video:PATH | images:DIR | stream:URL",
    )  # fmt: skip
    parser.add_argument(
        "--simulated-drives", action="store_true",
        help="run the two simulated drives in this process on a private virtual bus (as demo does)",
    )  # fmt: skip
    parser.add_argument("--interface", help="override can.interface (e.g. socketcan, virtual)")
    parser.add_argument("--channel", help="override can.channel (e.g. vcan0)")
    parser.add_argument(
        "--bus-log", metavar="PATH", type=Path, help="record all bus traffic (.log candump, .asc)"
    )
    parser.add_argument(
        "--startup-timeout", metavar="S", type=float, default=10.0,
        help="start the source after S s even if the drives are not healthy (stays latched); default 10",
    )  # fmt: skip
    parser.add_argument(
        "--record-evidence", metavar="PATH", type=Path,
        help="write every evidence frame the loop sees to an evidence log (replay with evidence-log:PATH)",
    )  # fmt: skip
    parser.add_argument(
        "--linger", action="store_true",
        help="keep running (latched on stale evidence) after a finite source ends, until SIGTERM",
    )  # fmt: skip
    parser.add_argument(
        "--no-services", action="store_true",
        help="run the bare loop: no control socket, metrics, journal or systemd notify",
    )  # fmt: skip
    parser.add_argument("--log-level", default=None, help="override daemon.log.level (DEBUG, INFO, ...)")
    parser.set_defaults(func=run)


def with_can_overrides(
    cfg: SupervisorConfig,
    *,
    interface: str | None = None,
    channel: str | None = None,
    bus_log: Path | None = None,
) -> SupervisorConfig:
    """The config with command-line bus overrides applied (validated again)."""
    update: dict[str, object] = {}
    if interface:
        update["interface"] = interface
    if channel:
        update["channel"] = channel
    if bus_log is not None:
        update["bus_log"] = str(bus_log)
        if bus_log.suffix.lower() == ".asc":
            update["bus_log_format"] = "asc"
    if not update:
        return cfg
    can_cfg = type(cfg.can).model_validate({**cfg.can.model_dump(), **update})
    return cfg.model_copy(update={"can": can_cfg})


def _bus_overrides(args: argparse.Namespace, cfg: SupervisorConfig) -> SupervisorConfig:
    if args.simulated_drives:  # a channel of our own: the drives are in this process only
        return with_can_overrides(
            cfg, interface="virtual", channel=f"gesture-sim-{os.getpid()}", bus_log=args.bus_log
        )
    return with_can_overrides(cfg, interface=args.interface, channel=args.channel, bus_log=args.bus_log)


def _load(args: argparse.Namespace) -> tuple[SupervisorConfig, EvidenceSource]:
    """Config and source (set-up path). Raises ConfigError / SourceError for bad input."""
    from supervisor.daemon.config_checks import load_checked_config  # noqa: PLC0415
    from supervisor.runtime.sources import ScenarioSource, open_source  # noqa: PLC0415

    spec: str = args.source
    if spec.startswith("scenario:"):
        source = ScenarioSource.from_file(Path(spec.partition(":")[2]))
        scenario = source.scenario
        cfg = load_checked_config(args.config, scenario.config, overrides_origins=scenario.config_origins)
        _configure_logging(cfg, args.log_level)
        return _bus_overrides(args, cfg), source
    cfg = _bus_overrides(args, load_checked_config(args.config))
    _configure_logging(cfg, args.log_level)
    kind = spec.partition(":")[0]
    if kind in _FRAME_KINDS:
        from supervisor.runtime.camera_source import CameraEvidenceSource  # noqa: PLC0415

        # the models take 5-50 s to load: say why nothing happens meanwhile
        log.info("start-up: loading the MediaPipe models and opening %s ...", spec)

        # camera:SPEC passes SPEC on (camera:0, camera:clip.mp4); video:, images:, stream: and
        # gst: are perception's own spellings and go through whole
        frames = spec.partition(":")[2] if kind == "camera" else spec
        return cfg, CameraEvidenceSource.open(frames or None, cfg)
    return cfg, open_source(spec)


def _configure_logging(cfg: SupervisorConfig, level: str | None) -> None:
    from supervisor.daemon.log_setup import configure_logging  # noqa: PLC0415

    log_cfg = cfg.daemon.log
    if level:
        log_cfg = type(log_cfg).model_validate({**log_cfg.model_dump(), "level": level.upper()})
    configure_logging(log_cfg)


def run(args: argparse.Namespace) -> int:
    from supervisor.runtime.startup_signals import StartupSignals  # noqa: PLC0415

    signals = StartupSignals.install()  # a SIGTERM during set-up ends as one in the loop does
    try:
        return _run(args, signals)
    finally:
        signals.restore()


def _run(args: argparse.Namespace, signals: StartupSignals) -> int:
    from pydantic import ValidationError  # noqa: PLC0415

    from supervisor.actuation.drive_bus import DriveBus  # noqa: PLC0415
    from supervisor.runtime.control_loop import ControlLoop, MonotonicClock  # noqa: PLC0415

    if args.simulated_drives and (args.interface or args.channel):
        print("gesture-supervisor run: --simulated-drives brings its own virtual bus; "
              "drop --interface/--channel", file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    started = time.monotonic()
    validator = None
    if args.config and not args.no_services:  # a reload's validating child imports during set-up
        from supervisor.daemon.reload_child import ValidatorChild  # noqa: PLC0415

        validator = ValidatorChild()  # on an early exit it ends by itself (its stdin closes)
        with contextlib.suppress(ConfigError):  # the first reload tries again and says why
            validator.start()
    try:
        cfg, source = _load(args)
    except ConfigError as exc:
        for line in exc.errors:
            print(line, file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SupervisorError, ValidationError) as exc:  # SourceError, ModelError name the device or model
        print(f"gesture-supervisor run: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    log.info("start-up: source ready after %.1f s; opening the bus %s %s",
             time.monotonic() - started, cfg.can.interface, cfg.can.channel)  # fmt: skip
    try:
        drives = DriveBus.open(cfg.can)
    except (BusOpenError, OSError) as exc:
        source.close()
        print(f"gesture-supervisor run: {exc}", file=sys.stderr)
        return 1
    simulated = None
    if args.simulated_drives:  # before the boot configuration: they answer its SDO requests
        from supervisor.actuation.simulated_drives import simulated_drives  # noqa: PLC0415

        simulated = simulated_drives(cfg.can)
        log.info("simulated drives: nodes %d and %d on virtual channel %s",
                 cfg.can.left_node_id, cfg.can.right_node_id, cfg.can.channel)  # fmt: skip
    # each drive boots on a thread of its own, and again after every reboot; the first boot is
    # waited for (bounded: a silent drive is probed can.boot_retries times, then the loop runs
    # latched with it 'waiting for boot-up'), so that a scenario's first reset finds them configured
    try:
        drives.configure_drives((cfg.control.max_linear_mps, cfg.control.max_angular_radps))
    except BusOpenError as exc:
        drives.close()
        source.close()
        print(f"gesture-supervisor run: {exc}", file=sys.stderr)
        return 1
    services = None
    if not args.no_services:
        from supervisor.daemon.services import DaemonServices  # noqa: PLC0415

        services = DaemonServices(cfg, Path(args.config) if args.config else None, source=args.source,
                                  simulated_drives=simulated is not None, validator=validator)
        try:
            services.start()
        except DaemonStartError as exc:
            drives.close()
            source.close()
            print(f"gesture-supervisor run: {exc}", file=sys.stderr)
            return 1
    clock: Clock = MonotonicClock() if simulated is None else simulated.clock(MonotonicClock())
    loop = ControlLoop(
        cfg, source, drives, clock=clock, stop_when_source_finished=not args.linger,
        startup_timeout_s=args.startup_timeout,
    )  # fmt: skip
    recorder = None
    if args.record_evidence is not None:
        from supervisor.runtime.sources import EvidenceLogRecorder  # noqa: PLC0415

        try:
            recorder = EvidenceLogRecorder(args.record_evidence)
        except OSError as exc:
            loop.close()
            if services is not None:
                services.stop(None, 1)
            print(f"gesture-supervisor run: cannot write {args.record_evidence}: {exc}", file=sys.stderr)
            return 1
        loop.observers.append(recorder)
    if services is not None:
        services.attach(loop, drive_setup=lambda: drives.setup_report)
    try:
        recording = _attach_recording(cfg, loop, services)
    except OSError as exc:  # the live view's address is taken or not ours
        loop.close()
        if services is not None:
            services.stop(None, 1)
        print(f"gesture-supervisor run: {exc}", file=sys.stderr)
        return 1
    bridge = None
    if cfg.ros2.enabled:  # DDS is imported only here; a failure to start is logged, the robot runs on
        from supervisor.runtime.ros2_bridge import Ros2Bridge  # noqa: PLC0415

        journal = services.journal if services is not None else None
        bridge = Ros2Bridge(cfg, journal_health=journal.health_dict if journal is not None else None)
        bridge.attach(loop)
        bridge.start()
        if services is not None:
            services.remote_counters["ros2"] = bridge.stats
    log.info(
        "control loop at %.0f Hz on %s %s, source %s; latched until the drives are healthy and reset "
        "(start-up took %.1f s)",
        cfg.control.rate_hz, cfg.can.interface, cfg.can.channel, args.source, time.monotonic() - started,
    )  # fmt: skip
    code = 1
    try:
        signals.hand_over(loop)
        code = loop.run()
    finally:
        if bridge is not None:
            bridge.stop()
        if recording is not None:
            recording.close()
        if services is not None:
            services.stop(loop, code)
        if recorder is not None:
            recorder.close()
        loop.close()
        if simulated is not None:
            simulated.close()
    return code


def _attach_recording(cfg: SupervisorConfig, loop: ControlLoop, services: DaemonServices | None
                      ) -> Recording | None:  # fmt: skip
    """The incident recorder and the live view as the config asks, and ``record`` on the socket.

    Raises:
        OSError: the live view cannot listen where configured.
    """
    from supervisor.daemon.paths import incidents_dir  # noqa: PLC0415
    from supervisor.recording.wiring import attach_recording  # noqa: PLC0415

    directory = incidents_dir(cfg.recorder) if cfg.recorder.enabled else None
    recording = attach_recording(cfg, loop, directory)
    recorder = recording.recorder if recording is not None else None
    if directory is not None:
        log.info("incident recorder: the last %g s and the next %g s of each e-stop, fault, reset into %s",
                 cfg.recorder.buffer_s, cfg.recorder.after_s, directory)  # fmt: skip
    if services is not None:
        def record(peer: PeerCredentials) -> dict[str, object]:
            if recorder is None:
                return {"ok": False, "error": "the incident recorder is off (recorder.enabled: false)"}
            return recorder.request(f"socket:{peer.user}")

        services.commands["record"] = record
        if recording is not None:
            services.status_sections["recording"] = recording.stats
    return recording
