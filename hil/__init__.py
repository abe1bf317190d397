"""Hardware-in-the-loop helpers: a simulated CiA 402 drive (``hil.drive_sim``), vcan set-up, the VM runner."""
