"""Who may command torque (docs/security.md): DDS security is not available here, so the driver
checks the publishers of /ankle/torque_command against ``allowed_command_publishers`` and, with a
shared key, authenticates every command (HMAC-SHA256, increasing sequence, fresh stamp).

Judged from the frames on the bus: a command that is refused never becomes a torque frame, and
the safe state follows within the watchdog period.
"""
from __future__ import annotations

import os
import shutil
import sys
import textwrap
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from emg_ankle_control import processes
from emg_ankle_msgs.msg import AnkleTorque
from fault_loop import (DRIVER_STATUS, SCHEDULING, WATCHDOG, ClosedLoop,
                        controller_args, record_time)
from vsem_harness import COUPLING, QOS

from vsem_driver.ros import command_auth
from vsem_driver.device import protocol as proto
from vsem_driver.ros import interface

pytestmark = pytest.mark.timeout(120)
BAD_TORQUE = 9.0     # N*m, the torque of every refused command: none of its frames may appear
GOOD_TORQUE = 5.0


# -- DDS security ----------------------------------------------------------------------------
GOVERNANCE = """<?xml version="1.0" encoding="UTF-8"?>
<dds>
  <domain_access_rules><domain_rule>
    <domains><id_range><min>0</min><max>230</max></id_range></domains>
    <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
    <enable_join_access_control>true</enable_join_access_control>
    <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
    <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
    <rtps_protection_kind>SIGN</rtps_protection_kind>
    <topic_access_rules><topic_rule>
      <topic_expression>*</topic_expression>
      <enable_discovery_protection>true</enable_discovery_protection>
      <enable_liveliness_protection>true</enable_liveliness_protection>
      <enable_read_access_control>true</enable_read_access_control>
      <enable_write_access_control>true</enable_write_access_control>
      <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
      <data_protection_kind>ENCRYPT</data_protection_kind>
    </topic_rule></topic_access_rules>
  </domain_rule></domain_access_rules>
</dds>
"""
PERMISSIONS = """<?xml version="1.0" encoding="UTF-8"?>
<dds>
  <permissions><grant name="{enclave}">
    <subject_name>CN={enclave}</subject_name>
    <validity>
      <not_before>2020-01-01T00:00:00</not_before><not_after>2040-01-01T00:00:00</not_after>
    </validity>
    <allow_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <publish><topics><topic>rt/ankle/torque_command</topic><topic>rt/rosout</topic>
        <topic>rt/parameter_events</topic></topics></publish>
      <subscribe><topics><topic>rt/emg/activation</topic><topic>rt/prosthesis/state</topic>
        </topics></subscribe>
    </allow_rule>
    <default>DENY</default>
  </grant></permissions>
</dds>
"""


def make_keystore(root, enclave: str) -> None:
    """An SROS2-layout keystore made with openssl: one CA (identity and permissions), the
    governance and the enclave's permissions signed with S/MIME, the enclave's certificate."""
    def openssl(*args):
        # runs to completion: nothing to stop
        processes.run(['openssl', *args], check=True, capture_output=True, timeout=30)
    public, private, enclaves = root / 'public', root / 'private', root / 'enclaves'
    directory = enclaves / enclave.strip('/')
    for path in (public, private, directory):
        path.mkdir(parents=True)
    ca_key, ca_cert = private / 'ca.key.pem', public / 'ca.cert.pem'
    openssl('req', '-x509', '-newkey', 'ec', '-pkeyopt', 'ec_paramgen_curve:prime256v1',
            '-nodes', '-keyout', ca_key, '-out', ca_cert, '-days', '30',
            '-subj', '/CN=emg_ankle_ca')
    (enclaves / 'governance.xml').write_text(GOVERNANCE)
    (directory / 'permissions.xml').write_text(PERMISSIONS.format(enclave=enclave))
    for xml in (enclaves / 'governance.xml', directory / 'permissions.xml'):
        openssl('smime', '-sign', '-text', '-in', xml, '-out', xml.with_suffix('.p7s'),
                '-signer', ca_cert, '-inkey', ca_key)
    openssl('req', '-newkey', 'ec', '-pkeyopt', 'ec_paramgen_curve:prime256v1', '-nodes',
            '-keyout', directory / 'key.pem', '-out', root / 'enclave.csr',
            '-subj', '/CN=' + enclave.replace('/', '\\/'))
    openssl('x509', '-req', '-in', root / 'enclave.csr', '-CA', ca_cert, '-CAkey', ca_key,
            '-CAcreateserial', '-out', directory / 'cert.pem', '-days', '30')
    shutil.copy(enclaves / 'governance.p7s', directory)
    for name in ('identity_ca.cert.pem', 'permissions_ca.cert.pem'):
        shutil.copy(ca_cert, public / name)
        shutil.copy(ca_cert, directory / name)


CREATE_NODE = textwrap.dedent("""
    import sys, rclpy
    rclpy.init(args=sys.argv)
    node = rclpy.create_node('msk_node')
    print('node created')
""")


@pytest.mark.skipif(shutil.which('openssl') is None, reason='needs openssl')
def test_dds_security_is_not_available_in_this_ros_build(ros_graph, tmp_path):
    """With a valid keystore, Enforce: rmw refuses to create the node (Fast DDS built without
    SECURITY=ON). Permissive with an enclave missing runs unsecured: no protection at all."""
    make_keystore(tmp_path / 'keystore', '/emg_ankle/msk_node')
    env = dict(ros_graph.env, ROS_SECURITY_ENABLE='true',
               ROS_SECURITY_KEYSTORE=str(tmp_path / 'keystore'))

    def run(strategy, enclave):
        # runs to completion: nothing to stop
        return processes.run([sys.executable, '-c', CREATE_NODE, '--ros-args', '--enclave',
                              enclave], env=dict(env, ROS_SECURITY_STRATEGY=strategy),
                             capture_output=True, text=True, timeout=60)
    enforced = run('Enforce', '/emg_ankle/msk_node')
    assert 'Found security directory' in enforced.stderr
    assert "This Fast DDS version doesn't have the security libraries" in enforced.stderr
    assert enforced.returncode != 0 and 'node created' not in enforced.stdout
    missing = run('Enforce', '/emg_ankle/intruder')
    assert missing.returncode != 0 and 'does not exist' in missing.stderr
    permissive = run('Permissive', '/emg_ankle/intruder')
    assert permissive.returncode == 0 and 'node created' in permissive.stdout


# -- allowed publishers ----------------------------------------------------------------------
def _enabled_stream(vsem, torque: float = GOOD_TORQUE) -> float:
    """Stream ``torque`` until it reaches the bus; nothing may stop the loop meanwhile."""
    start = vsem.stream(lambda t: torque)

    def flowing():
        return vsem.last_state().enabled and any(
            f.torque == pytest.approx(torque) for _, f in vsem.torque_frames(start))
    assert vsem.spin_until(lambda: flowing() or vsem.last_state().driver_fault_bits, 15.0), \
        vsem.evidence(start)
    vsem.assert_no_stop()
    return start


def _assert_safe_within_watchdog(vsem, t_fault: float, case: str) -> float:
    assert vsem.spin_until(lambda: vsem.first_safe_state_after(t_fault) is not None, 3.0), \
        vsem.evidence(t_fault)
    t_safe = vsem.first_safe_state_after(t_fault)
    bound = WATCHDOG + SCHEDULING
    assert t_safe - t_fault <= bound, f'safe state {1e3 * (t_safe - t_fault):.0f} ms after'
    record_time(case, t_safe - t_fault, bound)
    assert vsem.spin_until(lambda: vsem.last_state().driver_fault_bits
                           & interface.FAULT_UNAUTHORISED, 2.0), vsem.evidence(t_fault)
    vsem.spin(0.3)    # only zero torque from now on, though valid commands keep coming
    assert all(f.torque == 0.0 for _, f in vsem.torque_frames(t_safe))
    assert not [f for _, f in vsem.recorder.of(proto.EnableCommand, t_safe) if f.enable]
    return t_safe


def test_unauthorised_publisher_safe_state_within_watchdog(vsem, repeat):
    _enabled_stream(vsem)
    intruder = vsem.graph.node(f'teleop_{repeat}')
    t_fault = time.monotonic()
    publisher = intruder.create_publisher(AnkleTorque, '/ankle/torque_command', QOS)
    _assert_safe_within_watchdog(vsem, t_fault, 'unauthorised publisher (from its creation)')
    assert f'/teleop_{repeat}' in vsem.last_state().fault_text
    response = vsem.set_enabled(True)
    assert not response.success and f'/teleop_{repeat}' in response.message
    intruder.destroy_publisher(publisher)
    assert vsem.spin_until(lambda: vsem.set_enabled(True).success, 5.0)
    t_enabled = time.monotonic()
    assert vsem.spin_until(lambda: any(f.torque == pytest.approx(GOOD_TORQUE)
                                       for _, f in vsem.torque_frames(t_enabled)), 5.0)


# -- authenticated commands ------------------------------------------------------------------
@pytest.fixture
def key_file(tmp_path):
    return command_auth.new_key_file(tmp_path / 'command.key')


def _publish(vsem, sequence: int, stamp_ns: int, torque: float, frame_id: str) -> None:
    msg = AnkleTorque(sequence=sequence, torque=torque)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame_id
    vsem.command_pub.publish(msg)


@pytest.mark.parametrize('attack', ['unsigned', 'forged', 'replayed'])
def test_refused_command_is_never_sent(vsem_factory, key_file, attack):
    # the stream stops while the attack is set up: a watchdog of 1 s, so that a stall of the
    # loaded machine there is not a stream stall (the watchdog is not what this test is about)
    vsem = vsem_factory(driver_args=('-p', f'command_key_file:={key_file}',
                                     '-p', 'safety.command_timeout:=1.0',
                                     '-p', 'safety.ride_through_max_stall:=2.0'))
    key = command_auth.load_key(key_file)
    vsem.commands.key = key
    _enabled_stream(vsem)
    vsem.stop_stream()
    # 50 ms without commands (far inside the watchdog): the rate limit (2000 N*m/s) then lets
    # the step from GOOD_TORQUE to BAD_TORQUE through in one frame; a replay seed published 1 ms
    # after the last stream command went out rate-limited on a fast machine, never at BAD_TORQUE
    vsem.spin(0.05)
    now = vsem.node.get_clock().now().nanoseconds
    sequence = 10**6   # above the stream's
    if attack == 'replayed':   # a valid command, then the same message again
        _publish(vsem, sequence, now, BAD_TORQUE, command_auth.sign_command(
            key, sequence, now, BAD_TORQUE))
        assert vsem.spin_until(lambda: any(f.torque == BAD_TORQUE
                                           for _, f in vsem.torque_frames()), 5.0)
    t_fault = time.monotonic()
    if attack == 'unsigned':
        _publish(vsem, sequence, now, BAD_TORQUE, '')
    elif attack == 'forged':
        _publish(vsem, sequence, now, BAD_TORQUE,
                 command_auth.sign_command(os.urandom(32), sequence, now, BAD_TORQUE))
    else:
        _publish(vsem, sequence, now, BAD_TORQUE,
                 command_auth.sign_command(key, sequence, now, BAD_TORQUE))
    vsem.stream(lambda t: GOOD_TORQUE)   # the genuine stream goes on
    _assert_safe_within_watchdog(vsem, t_fault, f'{attack} command (from its publication)')
    expected = 1 if attack == 'replayed' else 0
    assert sum(1 for _, f in vsem.torque_frames() if f.torque == BAD_TORQUE) == expected
    assert {'unsigned': 'not signed', 'forged': 'wrong signature',
            'replayed': 'replayed'}[attack] in vsem.last_state().fault_text
    assert vsem.set_enabled(True).success
    t_enabled = time.monotonic()
    assert vsem.spin_until(lambda: any(f.torque == pytest.approx(GOOD_TORQUE)
                                       for _, f in vsem.torque_frames(t_enabled)), 5.0)


def test_stale_signed_command_is_dropped_not_sent(vsem_factory, key_file):
    """Correctly signed but 2 s old (a lagging pipeline, or a replay after an enable reset the
    sequence): dropped and counted, never sent; the genuine stream goes on undisturbed."""
    vsem = vsem_factory(driver_args=('-p', f'command_key_file:={key_file}'))
    key = command_auth.load_key(key_file)
    vsem.commands.key = key
    diagnostics = []
    vsem.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 100)
    start = _enabled_stream(vsem)
    old = vsem.node.get_clock().now().nanoseconds - 2_000_000_000
    _publish(vsem, 10**6, old, BAD_TORQUE, command_auth.sign_command(key, 10**6, old,
                                                                      BAD_TORQUE))

    def counted():
        return any(kv.key == 'stale_commands_dropped' and int(kv.value) >= 1
                   for a in diagnostics for s in a.status for kv in s.values)
    assert vsem.spin_until(counted, 5.0)
    assert not [f for _, f in vsem.torque_frames() if f.torque == BAD_TORQUE]
    assert 'dropped: torque command #1000000 stamp is +2.' in vsem.graph.log('vsem_driver_node')
    t = time.monotonic()
    assert vsem.spin_until(lambda: len(vsem.torque_frames(t)) > 20, 5.0)
    assert not [s for ts, s in vsem.states if ts >= start and s.driver_fault_bits
                & interface.FAULT_UNAUTHORISED]


def test_signed_stream_of_msk_node_drives_the_device(ros_graph, vsem_factory, key_file):
    key_args = ('-p', f'command_key_file:={key_file}')
    vsem = vsem_factory(driver_args=key_args, sim_args=COUPLING)
    loop = ClosedLoop(ros_graph, vsem, msk_args=key_args, record_commands=True)
    key = command_auth.load_key(key_file)
    for _, command in loop.commands[-100:]:
        stamp = command.header.stamp.sec * 1_000_000_000 + command.header.stamp.nanosec
        assert command.header.frame_id == command_auth.sign_command(
            key, command.sequence, stamp, command.torque)
    loop.wait_diagnosed(DRIVER_STATUS, 'enabled', time.monotonic())
    assert any(kv.key == 'commands_authenticated' and kv.value == 'True'
               for s in loop.statuses(DRIVER_STATUS) for kv in s.values)
    assert not vsem.last_state().driver_fault_bits
    loop.assert_frames_within_limits()


def test_key_file_readable_by_others_is_refused(ros_graph, vsem_factory, key_file):
    key_file.chmod(0o644)
    done = ros_graph.run('emg_ankle_control', 'msk_node',
                         *controller_args('-p', f'command_key_file:={key_file}'), timeout=60)
    assert done.returncode == 2
    assert 'has mode 0644: allowed is 0600' in done.stderr and 'Traceback' not in done.stderr
    ros_graph.start('vsem_driver', 'vsem_driver_node', '--ros-args', '-p', 'autostart:=true',
                    '-p', 'can_interface:=virtual', '-p', 'can_channel:=unused',
                    '-p', f'command_key_file:={key_file}')
    assert ros_graph.spin_until(
        lambda: 'configure failed: command_key_file' in ros_graph.log('vsem_driver_node'), 20.0), \
        ros_graph.log('vsem_driver_node')
    assert 'mode 0644' in ros_graph.log('vsem_driver_node')
