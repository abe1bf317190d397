"""ROS 2 on the wire: the supervisor's topics on DDS (Eclipse Cyclone DDS), an edge.

* :mod:`supervisor.ros2.topics`: topic and type names as ROS 2 maps them to DDS, the QoS of each
  topic, the diagnostic status value (pure, no DDS import);
* :mod:`supervisor.ros2.cyclone_config`: the Cyclone DDS configuration for ``ros2:`` (pure);
* :mod:`supervisor.ros2.messages`: the ROS 2 message types as IDL structs (imports cyclonedds);
* :mod:`supervisor.ros2.link`: one DDS participant with the writers and the e-stop reader
  (imports cyclonedds).

Only :mod:`supervisor.runtime.ros2_bridge` uses the last two, and only once ``ros2.enabled`` is
true: with it off (the default) nothing DDS is imported.
"""
