<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of emg-ankle: every ROS 2 participant talks UDPv4 on 127.0.0.1 only.
  - no shared-memory transport (its port health check can hold a publish() for 1/3 s),
  - no multicast: discovery by unicast to the loopback initial peers,
  - nothing leaves loopback (the only interface allowed is 127.0.0.1).
  Loaded through FASTRTPS_DEFAULT_PROFILES_FILE with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
  (scripts/env.sh, the launchers and the tests), so that this file, not rmw_fastrtps, decides the
  transports. To run the graph across hosts, see docs/networking.md (a copy of this file with
  the hosts' interface and peers).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>emg_ankle_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- initial peers: participant ids 0..31 of the domain on this host (a graph and its
             tools have about 12; the default, 4, would leave the later ones undiscovered) -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="emg_ankle_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>emg_ankle_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
