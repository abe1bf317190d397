# ROS 2 on this machine only: DDS on the loopback interface, no multicast, discovery by unicast
# to 127.0.0.1. Try the topics without any traffic leaving the machine:
#   gesture-supervisor demo --ros2 --config config/ros2-loopback.yaml
#   build/fastdds-probe --domain 0 --namespace /robot1          (hil/fastdds/build makes it)
ros2:
  enabled: true
  domain_id: 0
  namespace: /robot1
  interface: lo
  multicast: false
  peers: [127.0.0.1]
