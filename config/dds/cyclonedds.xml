<?xml version="1.0" encoding="UTF-8"?>
<!--
  Cyclone DDS settings for a swarm (loaded through CYCLONEDDS_URI, which the runner sets with
  the rmw option of experiment (rmw_cyclonedds_cpp); for nodes started by hand:
  export CYCLONEDDS_URI=file://<install>/share/swarm_bringup/config/dds/cyclonedds.xml).

  Every ROS process is one DDS participant. Where Cyclone discovers by unicast (localhost
  only, static peers) each participant on a host takes a participant index that fixes its
  unicast ports, and rmw_cyclonedds_cpp allows automatic indices up to 32 only: the next
  process on that host cannot create its participant. A slave host of a large swarm runs
  more (one per slave with one slave per process). 119 is the largest index whose ports stay
  inside the domain's 250-port block (7410 + 250 D + 2 i + 1 < 7400 + 250 (D + 1)).

  Discovery (multicast, the interfaces) stays as ROS_AUTOMATIC_DISCOVERY_RANGE and
  ROS_STATIC_PEERS set it: rmw_cyclonedds_cpp applies them over this file.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>119</MaxAutoParticipantIndex>
    </Discovery>
  </Domain>
</CycloneDDS>
