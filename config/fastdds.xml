<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant defaults of every process the project starts (dp-run, its nodes, the
  CLIs), unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE names another file.
  Only discovery timing is set here; the transports and the discovery range are left to the
  RMW (ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="dp_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <!-- Period of a participant's announcement of itself (s), after its first five.
               A graph's processes start within a second of each other, and an announcement
               that one of them misses in that burst is made good only by the next periodic
               one: at Fast DDS's default of 3 s, a graph waits 3 s more for it about half the
               time. Twice a second costs a few hundred bytes per participant. -->
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
          <!-- A participant not heard from for this long is gone (s): Fast DDS's default,
               kept so that a partitioned link still has its 20 s of grace. -->
          <leaseDuration>
            <sec>20</sec>
          </leaseDuration>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
