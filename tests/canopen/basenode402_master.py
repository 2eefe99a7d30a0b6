#!/usr/bin/env python3
"""A standard CANopen master against vcan-sim: python-canopen's BaseNode402, loaded from
the shipped EDS, with no rtobd code in it. Run by tests/vcan.rs
(`python_canopen_master_drives_a_simulated_drive_to_operation_enabled_in_cst`).

Usage: basenode402_master.py INTERFACE EDS NODE_PDO NODE_SDO

NODE_PDO is driven the way BaseNode402 does by default: the PDO configuration is read
over SDO in pre-operational, then the controlword goes out in the default RPDO1 and the
statusword comes back in the default event-driven TPDO1. NODE_SDO is driven through SDO
alone (no PDO is read or sent: read_pdos=False). For each: NMT pre-operational ->
operational, CST, Operation Enabled, a torque, the position moves; then an unknown
object is read and must abort with 0x06020000 (object does not exist). Prints one line
per step and exits 0 when every check passed.
"""
import sys
import time

import canopen
from canopen.profiles.p402 import BaseNode402
from canopen.sdo.exceptions import SdoAbortedError

# Wall-clock timeouts of the master: the emulated VM runs 10-50x slower than a real
# host, so an SDO round trip or a state change can take far longer than on hardware.
# They bound the waits; the checks are on states and values, not on time.
canopen.sdo.client.SdoClient.RESPONSE_TIMEOUT = 5.0
BaseNode402.TIMEOUT_SWITCH_OP_MODE = 10.0
BaseNode402.TIMEOUT_SWITCH_STATE_FINAL = 20.0
BaseNode402.TIMEOUT_SWITCH_STATE_SINGLE = 10.0
BaseNode402.TIMEOUT_CHECK_TPDO = 5.0


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        sys.exit(1)


def drive(network, eds, node_id, read_pdos):
    how = "PDO (default mapping)" if read_pdos else "SDO only"
    node = BaseNode402(node_id, eds)
    network.add_node(node)
    node.nmt.state = "PRE-OPERATIONAL"
    time.sleep(0.2)
    check(node.sdo[0x1000].raw & 0xFFFF == 402, f"node {node_id}: device type says CiA 402")
    node.setup_402_state_machine(read_pdos=read_pdos)
    if read_pdos:
        check(0x6041 in node.tpdo_values, f"node {node_id}: statusword found in a TPDO")
        check(0x6040 in node.rpdo_pointers, f"node {node_id}: controlword found in an RPDO")
    node.nmt.state = "OPERATIONAL"
    time.sleep(0.2)
    node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
    check(node.sdo[0x6061].raw == 10, f"node {node_id}: mode of operation display = 10 (CST)")
    node.state = "OPERATION ENABLED"
    check(node.state == "OPERATION ENABLED", f"node {node_id} via {how}: Operation Enabled")
    start = node.sdo[0x6064].raw
    # 15 % of rated torque: more than gravity (the link is horizontal) and friction.
    node.sdo[0x6071].raw = 150
    deadline = time.monotonic() + 30.0
    moved = 0
    while time.monotonic() < deadline:
        moved = node.sdo[0x6064].raw - start
        if moved > 10_000:
            break
        time.sleep(0.05)
    check(moved > 10_000, f"node {node_id}: position moved {moved} increments under torque")
    check(node.sdo[0x6077].raw > 0, f"node {node_id}: torque actual is positive")
    node.sdo[0x6071].raw = 0
    try:
        node.sdo.upload(0x2345, 0)
        check(False, f"node {node_id}: reading 0x2345 aborts")
    except SdoAbortedError as e:
        check(e.code == 0x06020000, f"node {node_id}: unknown object aborts with 0x{e.code:08X}")
    try:
        node.sdo.upload(0x6041, 7)
        check(False, f"node {node_id}: reading 0x6041:7 aborts")
    except SdoAbortedError as e:
        check(e.code == 0x06090011, f"node {node_id}: unknown sub-index aborts with 0x{e.code:08X}")
    node.state = "SWITCH ON DISABLED"
    check(node.sdo[0x6041].raw & 0x4F == 0x40, f"node {node_id}: switched off again")


def main():
    interface, eds, node_pdo, node_sdo = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    network = canopen.Network()
    network.connect(interface="socketcan", channel=interface)
    try:
        drive(network, eds, node_pdo, read_pdos=True)
        drive(network, eds, node_sdo, read_pdos=False)
    finally:
        network.disconnect()
    print("all checks passed", flush=True)


if __name__ == "__main__":
    main()
