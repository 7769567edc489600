"""Protocol 2.0 codec against hand-made packets (the e-Manual's examples), and against the
Dynamixel SDK's own packet code."""

from __future__ import annotations

import pytest

from envs import dxl_protocol as p

# The ROBOTIS e-Manual's example packets (Protocol 2.0 page), byte for byte.
PING = "FF FF FD 00 01 03 00 01 19 4E"
PING_STATUS = "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"  # model 1030 (XM430-W210), firmware 38
READ = "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"  # ID 1, address 132, 4 bytes
READ_STATUS = "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"  # value 166
WRITE = "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"  # ID 1, address 116 <- 512
WRITE_STATUS = "FF FF FD 00 01 04 00 55 00 A1 0C"
SYNC_READ = "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"  # IDs 1, 2: address 132, 4 bytes
SYNC_READ_STATUS_2 = "FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"  # ID 2: 2079
SYNC_WRITE = "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87"


BC, INST = p.BROADCAST_ID, p.Instruction


def h(text: str) -> bytes:
    return bytes.fromhex(text)


def test_crc_of_the_standard_check_string_and_the_manual_packets():
    assert p.crc16(b"123456789") == 0xFEE8  # CRC-16/BUYPASS check value
    for packet in (PING, PING_STATUS, READ, READ_STATUS, WRITE, WRITE_STATUS, SYNC_READ, SYNC_WRITE):
        raw = h(packet)
        assert p.crc16(raw[:-2]) == raw[-2] | raw[-1] << 8, packet


def test_encoding_reproduces_the_manual_packets():
    assert p.encode(1, p.Instruction.PING) == h(PING)
    assert p.encode_status(1, 0, bytes((0x06, 0x04, 0x26))) == h(PING_STATUS)
    assert p.encode(1, p.Instruction.READ, p.read_params(132, 4)) == h(READ)
    assert p.encode_status(1, 0, (166).to_bytes(4, "little")) == h(READ_STATUS)
    assert p.encode(1, p.Instruction.WRITE, p.write_params(116, (512).to_bytes(4, "little"))) == h(WRITE)
    assert p.encode_status(1) == h(WRITE_STATUS)
    assert p.encode(BC, INST.SYNC_READ, p.sync_read_params(132, 4, [1, 2])) == h(SYNC_READ)
    data = {1: (150).to_bytes(4, "little"), 2: (170).to_bytes(4, "little")}
    assert p.encode(BC, INST.SYNC_WRITE, p.sync_write_params(116, 4, data)) == h(SYNC_WRITE)


def test_decoding_the_manual_packets():
    status = p.decode(h(SYNC_READ_STATUS_2))
    assert status.is_status and status.servo_id == 2 and status.error == 0
    assert int.from_bytes(status.params, "little") == 2079
    write = p.decode(h(WRITE))
    assert (write.servo_id, write.instruction) == (1, p.Instruction.WRITE)
    assert write.params == bytes((0x74, 0x00, 0x00, 0x02, 0x00, 0x00))


def test_byte_stuffing_inserts_fd_after_ff_ff_fd_and_the_length_counts_it():
    # Goal Position 0x00FDFFFF: its bytes FF FF FD 00 contain a header; the sent packet has an
    # extra FD after them, the length field says 10 (9 + 1 stuffed byte), the CRC covers it.
    params = p.write_params(116, (0x00FDFFFF).to_bytes(4, "little"))
    packet = p.encode(1, p.Instruction.WRITE, params)
    body = "03 74 00 FF FF FD FD 00"
    head = "FF FF FD 00 01 0A 00"
    crc = p.crc16(h(head + body))
    assert packet == h(head + body) + bytes((crc & 0xFF, crc >> 8))
    assert p.decode(packet).params == params
    assert p.unstuff(p.stuff(b"\xff\xff\xfd\xff\xff\xfd")) == b"\xff\xff\xfd\xff\xff\xfd"


def test_the_sdk_builds_the_same_packet_and_accepts_our_status():
    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler

    sdk = Protocol2PacketHandler()
    unstuffed = list(bytes(p.HEADER) + bytes((1, 9, 0, 0x03, 0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00)) + b"\0\0")
    stuffed = sdk.addStuffing(unstuffed)
    ours = p.encode(1, p.Instruction.WRITE, p.write_params(116, (0x00FDFFFF).to_bytes(4, "little")))
    assert bytes(stuffed[:-2]) == ours[:-2]
    assert sdk.updateCRC(0, list(ours), len(ours) - 2) == ours[-2] | ours[-1] << 8


def test_decode_names_what_is_wrong():
    bad = bytearray(h(PING))
    bad[-1] ^= 0xFF
    with pytest.raises(p.PacketError, match=r"^packet CRC: expected 0x4e19, got 0x"):
        p.decode(bytes(bad))
    with pytest.raises(p.PacketError, match=r"^packet length field: says 3 bytes follow it, got 4"):
        p.decode(h(PING) + b"\x00")
    with pytest.raises(p.PacketError, match=r"^packet header: expected ff ff fd 00, got ff ff fe 00"):
        p.decode(h("FF FF FE 00 01 03 00 01 19 4E"))


def test_reader_splits_a_stream_skips_noise_and_drops_bad_crc():
    reader = p.PacketReader()
    stream = b"\x00\x13" + h(PING) + h(READ)
    bad = bytearray(h(WRITE))
    bad[9] ^= 1
    stream += bytes(bad) + h(SYNC_WRITE)
    got = []
    for k in range(0, len(stream), 5):  # arrives in pieces, headers split across reads
        got += reader.feed(stream[k : k + 5])
    assert [pk.instruction for pk in got] == [INST.PING, INST.READ, INST.SYNC_WRITE]
    assert reader.crc_errors == 1 and reader.skipped_bytes == 2


def test_fast_sync_read_status_is_what_the_sdk_parses():
    from dynamixel_sdk.robotis_def import COMM_SUCCESS

    replies = [(1, 0, bytes(range(21))), (5, 0x80, bytes(range(21, 42)))]
    packet = p.fast_sync_read_status(replies)
    assert packet[4] == p.BROADCAST_ID and packet[7] == p.STATUS
    assert p.crc16(packet[:-2]) == packet[-2] | packet[-1] << 8
    assert len(packet) == 10 + 2 * (21 + 4)

    class Port:  # the SDK reads from a port object; hand it the packet
        def __init__(self, data):
            self.data, self.is_using = data, True

        def readPort(self, n):  # noqa: N802 - the SDK's name
            out, self.data = self.data[:n], self.data[n:]
            return out

        def isPacketTimeout(self):  # noqa: N802
            return True

    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler

    data, result, _ = Protocol2PacketHandler().fastSyncReadRx(Port(packet), p.BROADCAST_ID, 2 * 25)
    assert result == COMM_SUCCESS
    assert bytes(data[:2]) == b"\x00\x01" and bytes(data[2:23]) == bytes(range(21))
    assert bytes(data[25:27]) == b"\x80\x05"


def test_wire_time():
    assert p.wire_seconds(100, 1_000_000) == pytest.approx(1e-3)
