"""The control loop and what feeds it: evidence sources (camera, scenario, evidence log), start-up
signals, and the ROS 2 bridge (a loop observer). The daemon's services around the loop are
:mod:`supervisor.daemon`, one layer up."""
