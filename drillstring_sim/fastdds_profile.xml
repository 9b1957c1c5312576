<?xml version="1.0" encoding="UTF-8" ?>
<!--
  drillstring's default Fast DDS participant profile (used when FASTRTPS_DEFAULT_PROFILES_FILE and
  FASTDDS_DEFAULT_PROFILES_FILE are unset): a 2 s participant lease, announced every 0.5 s.

  Why: a process that is killed (SIGKILL, crash) cannot say goodbye, and a reliable writer keeps it
  matched until its lease expires. Meanwhile a new subscriber of that writer (a controller started
  in place of the killed one) receives nothing: measured with Fast DDS from the Jazzy wheels, a
  blackout of about 6 s with the default lease, about 3 s with this one.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="drillstring_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>2</sec></leaseDuration>
          <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
