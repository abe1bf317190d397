"""The Cyclone DDS configuration (XML) for a ``ros2:`` section (pure).

Written out in full instead of read from ``CYCLONEDDS_URI``, so the daemon's DDS behaviour is
what its validated config says: the interface, multicast or unicast discovery, the peers.
``ParticipantIndex auto`` gives the participant a well-known unicast port
(7400 + 250 · domain + 10 + 2 · index), so unicast peers find it without multicast.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from supervisor.config.ros2 import Ros2Config

# participant indices probed on each peer address (and taken by this process)
MAX_AUTO_PARTICIPANT_INDEX = 30


def cyclone_config_xml(cfg: Ros2Config) -> str:
    """The ``<CycloneDDS>`` document for ``cfg`` (domain id is chosen by the participant)."""
    interfaces = ""
    if cfg.interface is not None:
        interfaces = f"<Interfaces><NetworkInterface name={quoteattr(cfg.interface)}/></Interfaces>"
    multicast = "true" if cfg.multicast else "false"
    peers = "".join(f"<Peer address={quoteattr(p)}/>" for p in cfg.peers)
    return (
        '<CycloneDDS><Domain id="any">'
        f"<General>{interfaces}<AllowMulticast>{multicast}</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{MAX_AUTO_PARTICIPANT_INDEX}</MaxAutoParticipantIndex>"
        f"{'<Peers>' + peers + '</Peers>' if peers else ''}</Discovery>"
        "<Tracing><Verbosity>warning</Verbosity><OutputFile>stderr</OutputFile></Tracing>"
        "</Domain></CycloneDDS>"
    )
