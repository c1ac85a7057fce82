# deadzone_es_ros — real-time measures for a robot deployment (overlay; lockstep ignores them).
#
#   deadzone-es run --mode realtime --config config/physical.yaml --config config/realtime.yaml
#   ros2 run deadzone_es_ros plant --ros-args --params-file physical.yaml --params-file realtime.yaml -p mode:=realtime
#
# SCHED_FIFO and mlockall need root, CAP_SYS_NICE / CAP_IPC_LOCK or the matching ulimits
# (rtprio, memlock); where the OS refuses, each node says so in one line and runs on at normal
# priority. wake_margin: the plant sleeps to 0.3 ms before each deadline and waits out the rest
# awake, which only pays at SCHED_FIFO (at normal priority the busy wait gets preempted).
/**:
  ros__parameters:
    realtime.priority: 50
    realtime.lock_memory: true
    realtime.wake_margin: 0.0003
