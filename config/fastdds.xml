<?xml version="1.0" encoding="UTF-8" ?>
<!--
  deadzone_es_ros: Fast DDS tuned for a robot whose nodes crash and are restarted.

  Measured with `deadzone-es bench restart` (README "Running on a robot"): with Fast DDS's
  defaults a node restarted right after a SIGKILL waited 3-23 s for its first input; with this
  profile it has it within a second. Three causes, three settings:

  * Participant discovery. A participant re-announces itself every 3 s and a silent one is
    dropped after 20 s. Here: 10 initial announcements 50 ms apart, then every 250 ms, and a
    5 s lease (a few small discovery packets per second).
  * Shared memory. A restarted process takes the first free participant id, i.e. the dead
    one's, and with it the dead process's shared-memory port, which its peers' sends then found
    stale: nothing reached the new process for ~2.1 s, reliable or best effort. User data goes
    over UDP here (any interface: loopback on one host, the link between two hosts), so a new
    process gets fresh sockets; discovery traffic keeps Fast DDS's transports.
  * Heartbeats. A new reliable reader delivers nothing until a heartbeat of the writer tells
    it where the sequence starts; when the first one reaches it before it knows the writer, the
    next comes a heartbeat period later: 3 s by default, 100 ms here (a few more small packets).

  Nothing here changes where discovery goes: ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST here,
  SUBNET across hosts) still decides that. deadzone-es run / Graph use this profile unless
  FASTRTPS_DEFAULT_PROFILES_FILE is already set; with ros2 run:
    export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/deadzone_es_ros/config/fastdds.xml
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="deadzone_es_ros_participant" is_default_profile="true">
      <rtps>
        <!-- user data over UDP, not shared memory (see above) -->
        <defaultUnicastLocatorList>
          <locator><udpv4/></locator>
        </defaultUnicastLocatorList>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>5</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
            <initialAnnouncements>
              <count>10</count>
              <period><sec>0</sec><nanosec>50000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="deadzone_es_ros_writer" is_default_profile="true">
      <times>      <!-- a new reader learns where the sequence starts within 100 ms (see above) -->
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
