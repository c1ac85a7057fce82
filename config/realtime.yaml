# deadzone_es_ros — real-time measures for a robot deployment (overlay; lockstep ignores them).
#
#   deadzone-es run --mode realtime --config config/physical.yaml --config config/realtime.yaml
#   ros2 run deadzone_es_ros plant --ros-args --params-file physical.yaml --params-file realtime.yaml -p mode:=realtime
#
# SCHED_FIFO and mlockall need root, CAP_SYS_NICE / CAP_IPC_LOCK or the matching ulimits
# (rtprio, memlock); where the OS refuses, each node says so in one line and runs on at normal
# priority. wake_margin: the plant sleeps to 0.3 ms before each deadline and waits out the rest
# awake, which only pays at SCHED_FIFO (at normal priority the busy wait gets preempted).
#
# Priorities follow the control path: the plant (the robot driver's loop) above the controller,
# which must answer each measurement within the period, above the seeker, whose δ only has to
# arrive for a later step (the recorder runs at normal priority, nice 10). With all three at one
# priority the seeker, woken by the same tick, held a CPU the controller waited for (README
# "Performance"). `/**/<node>` matches the node in any namespace.
/**:
  ros__parameters:
    realtime.priority: 50
    realtime.lock_memory: true
    realtime.wake_margin: 0.0003
/**/plant:
  ros__parameters:
    realtime.priority: 80
    plant.on_command_loss: fallback   # the default: the plant's own LQG holds the robot while the controller restarts (docs/safety.md)
    plant.late_window: 1.0            # [s] late-control rate window: a warning at 10 % late, the recovery at 2 % (docs/safety.md)
/**/controller:
  ros__parameters:
    realtime.priority: 70
/**/extremum_seeker:
  ros__parameters:
    realtime.priority: 30
