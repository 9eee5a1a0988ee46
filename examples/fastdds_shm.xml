<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for camera images on one computer: shared memory only, with segments
  large enough for a whole 960x540 rgb8 frame (1.5 MB; Fast DDS's default segment is 0.5 MB,
  so larger samples go over UDP, where they are cut into fragments).

  Give it to every process on both ends (the camera driver, or `sevnav ros2 play`, and
  `sevnav ros2 run`):

      export FASTDDS_DEFAULT_PROFILES_FILE=examples/fastdds_shm.xml

  Processes with it talk to each other only, and only on this computer (no network
  transport at all): to reach other computers too, add a UDPv4 transport_descriptor and
  list it under userTransports.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>shm_large_samples</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="sevnav_shared_memory" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>shm_large_samples</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
