"""config/indicator.eds (og-plant --write-indicator-eds) loads in python canopen as node 0x20.

The C++ test test_indicator_node checks that the shipped file is the generated one; this checks
that a canopen master sees the objects the dial indicator serves (docs/drive-sim.md).
"""

from __future__ import annotations

from pathlib import Path

import canopen
from canopen.objectdictionary import INTEGER32, UNSIGNED8, UNSIGNED16, UNSIGNED32

ROOT = Path(__file__).resolve().parents[2]
EDS = ROOT / "config" / "indicator.eds"


def test_indicator_eds_loads_with_the_cia406_objects_for_node_0x20() -> None:
    od = canopen.import_od(str(EDS), 0x20)
    assert od.device_information.product_name == "og-plant dial indicator"
    assert od[0x1000].default == 0x00060196  # CiA 406, incremental linear encoder
    assert od[0x1000].data_type == UNSIGNED32
    assert od[0x1018][4].default == 0x20  # serial number = $NODEID
    position = od[0x6004]
    assert position.data_type == INTEGER32
    assert position.readable and not position.writable
    preset = od["Preset value"]
    assert preset.index == 0x6003
    assert preset.data_type == INTEGER32 and preset.writable
    placement = od[0x2100]
    assert isinstance(placement, canopen.objectdictionary.ODRecord)
    assert placement[1].name == "Placement code"
    assert placement[1].data_type == UNSIGNED8 and placement[1].writable
    assert placement[1].default == 0xFF  # not mounted
    assert not placement[2].writable and not placement[3].writable
    assert od[0x6503].data_type == UNSIGNED16
    assert od[0x6504].default == 0x3001  # position error, not mounted, out of travel
    assert od[0x6005][1].default == 10_000  # 10 um step, in nm
    assert 0x1010 not in od  # nothing to save: the indicator has no persistent parameters


def test_a_local_node_from_the_eds_answers_a_remote_one_on_the_virtual_bus() -> None:
    server, client = canopen.Network(), canopen.Network()
    for net in (server, client):
        net.NOTIFIER_CYCLE = 0.02
        net.connect(interface="virtual", channel="ogtool-indicator-eds")
    try:
        local = canopen.LocalNode(0x20, str(EDS))
        server.add_node(local)
        remote = canopen.RemoteNode(0x20, str(EDS))
        client.add_node(remote)
        assert remote.sdo[0x1000].raw == 0x00060196
        remote.sdo["Preset value"].raw = -1234
        assert remote.sdo[0x6003].raw == -1234
        assert remote.sdo[0x2100]["Placement code"].raw == 0xFF
    finally:
        client.disconnect()
        server.disconnect()
