"""The incident recorder (MCAP) and the live view (Foxglove WebSocket): what the robot saw.

:mod:`.capture` taps the loop, the drive edge and the perception thread and turns what it sees
into timestamped messages (:mod:`.messages`, topics in :mod:`.topics`); :mod:`.recorder` keeps
the last seconds in a ring buffer (:mod:`.ring`) and writes one MCAP file per incident
(:mod:`.mcap_file`, :mod:`.channels`); :mod:`.store` lists, reads and bounds the files;
:mod:`.live_view` serves the same channels live. :func:`.wiring.attach_recording` puts them on a
loop. This layer sits above ``runtime`` (it observes the loop) and below ``cli``.
"""
