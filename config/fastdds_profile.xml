<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile the fo_control_ros nodes load (FASTRTPS_DEFAULT_PROFILES_FILE) when the
  environment names no profile file of its own; see docs/ros_loop.md.

  nackSupressionDuration: with the default of 0, every sample a reliable writer sends to a reliable
  reader in another process (the recorder) re-arms that reader's NACK-suppression timer, and the
  writer wakes its event thread for it: some 30 us more per publish, on the loop's critical path.
  At 20 ms it is armed at most 50 times a second per reader; the cost is a later repair of a lost
  sample (a NACK for it is ignored up to 20 ms after it was sent).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="fo_control_ros_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>20000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
