<?xml version="1.0" encoding="UTF-8" ?>
<!--
  deadzone_es_ros: Fast DDS participant discovery tuned for a robot whose nodes restart.

  With Fast DDS's defaults a participant re-announces itself every 3 s and a silent one is
  dropped after 20 s: a node restarted after a crash then sometimes waits up to one announcement
  period (~2.7 s measured) before its peers answer, and a dead publisher is counted for 20 s.
  Announcing every 250 ms (after 10 initial announcements 50 ms apart) and a 5 s lease make a
  restarted plant rejoin in ~1.5 s instead of ~3 s (README "Running on a robot"), at the price
  of a few small discovery packets per second. Nothing here changes where discovery goes:
  ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST here, SUBNET across hosts) still decides that.

  deadzone-es run / Graph use it unless FASTRTPS_DEFAULT_PROFILES_FILE is already set; with
  ros2 run:  export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/deadzone_es_ros/config/fastdds.xml
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="deadzone_es_ros_participant" is_default_profile="true">
      <rtps>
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
  </profiles>
</dds>
