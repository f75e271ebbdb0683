"""The NMEA 0183 driver: sentences field by field, the simulator's sentences round trip, bad
input counted and never raised, any chunking, and the UDP and TCP readers."""

from __future__ import annotations

import math
import socket
import threading
import time
from datetime import datetime, timezone

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fsai.drivers.nmea import KNOT_MPS, NmeaConfig, NmeaDriver, NmeaReader, parse_source
from fsai.msgs import GnssFix
from fsai.sim.wire_nmea import GEOID_SEPARATION_M, checksum, nmea_sentences, sentence

# published examples (the NMEA references' and Trimble's), their checksums as published
GGA = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
RMC = "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A"
VTG = "$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48"
HDT = "$GPHDT,274.07,T*03"
GGA_DGPS = "$GPGGA,172814.0,3723.46587704,N,12202.26957864,W,2,6,1.2,18.893,M,-25.669,M,2.0,0031*4F"
GST = "$GPGST,172814.0,0.006,0.023,0.020,273.6,0.023,0.020,0.031*6A"
GGA_RTK = "$GNGGA,172814.0,3723.46587704,N,12202.26957864,W,4,12,0.8,18.893,M,-25.669,M,1.0,0031*6A"
GGA_DR = "$GNGGA,000000.00,5204.7160000,N,00101.0140000,W,6,09,1.0,100.0,M,47.0,M,,*6B"
GGA_GLONASS = "$GLGGA,000000.00,5204.7160000,N,00101.0140000,W,4,09,1.0,100.0,M,47.0,M,,*6B"
GGA_EMPTY = "$GNGGA,000000.00,,,,,0,00,99.99,,,,,,*78"
RMC_VOID = "$GNRMC,000000.00,V,5204.7160000,N,00101.0140000,W,0.0,,010124,,,N*64"
GSV = "$GPGSV,3,1,11,10,63,137,17,07,61,098,15,05,59,290,20,08,54,157,30*70"
UNKNOWN = "$GPXYZ,1,2*4F"
BAD_FIELD = "$GPGGA,123519,48x7.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*0F"


def _decode(lines: list[str], config: NmeaConfig | None = None, stamp: float = 100.0):
    driver = NmeaDriver(config or NmeaConfig())
    fixes = []
    for line in lines:
        fixes += driver.feed(line + "\r\n", stamp)
    return fixes + driver.flush(), driver


def test_gga_and_rmc_field_by_field():
    (fix,), driver = _decode([GGA, RMC], NmeaConfig(stamp="sentence"))
    assert fix.frame_id == "gnss_link"
    assert fix.latitude_deg == pytest.approx(48.0 + 7.038 / 60.0, abs=1e-12)
    assert fix.longitude_deg == pytest.approx(11.0 + 31.0 / 60.0, abs=1e-12)
    assert fix.altitude_m == pytest.approx(545.4 + 46.9)  # MSL + geoid separation
    assert fix.fix is True
    assert fix.horizontal_sigma_m == NmeaConfig().sigma_gps_m  # quality 1, no GST
    assert fix.speed_mps == pytest.approx(22.4 * 1852.0 / 3600.0)
    assert fix.course_rad == pytest.approx(math.radians(90.0 - 84.4))  # ENU: from east, ccw
    assert math.isnan(fix.heading_rad)
    stamp = datetime(1994, 3, 23, 12, 35, 19, tzinfo=timezone.utc).timestamp()
    assert fix.stamp == pytest.approx(stamp, abs=1e-6)
    assert driver.last_gga["satellites"] == 8 and driver.last_gga["hdop"] == pytest.approx(0.9)
    assert driver.stats["sentences"] == 2 and driver.stats["fixes"] == 1


def test_vtg_and_hdt_join_the_epoch_they_arrive_with():
    (fix,), _ = _decode([GGA, VTG, HDT])
    assert fix.speed_mps == pytest.approx(10.2 / 3.6)  # km/h preferred to knots
    assert fix.course_rad == pytest.approx(math.radians(90.0 - 54.7))
    assert fix.heading_rad == pytest.approx(math.radians(90.0 - 274.07) + 2 * math.pi)
    assert -math.pi <= fix.heading_rad <= math.pi
    assert fix.stamp == pytest.approx(100.0 - NmeaConfig().latency_s)  # arrival less latency


def test_gst_sigma_is_used_over_the_quality_table():
    (dgps,), _ = _decode([GGA_DGPS, GST])
    assert dgps.horizontal_sigma_m == pytest.approx(math.sqrt((0.023**2 + 0.020**2) / 2))
    assert dgps.altitude_m == pytest.approx(18.893 - 25.669)
    assert dgps.latitude_deg == pytest.approx(37.0 + 23.46587704 / 60.0, abs=1e-12)
    assert dgps.longitude_deg == pytest.approx(-(122.0 + 2.26957864 / 60.0), abs=1e-12)
    (table,), _ = _decode([GGA_DGPS])
    assert table.horizontal_sigma_m == NmeaConfig().sigma_dgps_m
    (rtk,), _ = _decode([GGA_RTK], NmeaConfig(sigma_rtk_fixed_m=0.03))
    assert rtk.horizontal_sigma_m == 0.03


def test_fix_flag_by_quality_and_rmc_status():
    (dr,), _ = _decode([GGA_DR])
    assert dr.fix is False  # dead reckoning ranks below the default min_quality "gps"
    (dr,), _ = _decode([GGA_DR], NmeaConfig(min_quality="dead_reckoning"))
    assert dr.fix is True and dr.horizontal_sigma_m == NmeaConfig().sigma_dead_reckoning_m
    (gps,), _ = _decode([GGA], NmeaConfig(min_quality="rtk_fixed"))
    assert gps.fix is False
    (rtk,), _ = _decode([GGA_GLONASS], NmeaConfig(min_quality="rtk_fixed"))  # any talker
    assert rtk.fix is True
    (void,), _ = _decode([GGA_GLONASS, RMC_VOID])
    assert void.fix is False and math.isnan(void.course_rad)
    fixes, driver = _decode([GGA_EMPTY])
    assert fixes == [] and driver.stats["no_position"] == 1


def _sim_fix(lat: float, lon: float, course: float, heading: float = math.nan) -> GnssFix:
    return GnssFix(stamp=0.0, frame_id="gnss_link", latitude_deg=lat, longitude_deg=lon,
                   altitude_m=153.4567, fix=True, horizontal_sigma_m=0.021, course_rad=course,
                   speed_mps=12.3456, heading_rad=heading)  # fmt: skip


@pytest.mark.parametrize("lat, lon, course", [
    (52.07861234567, -1.01691234567, 2.9), (-33.86881234, 151.20929876, -3.1415),
    (0.0000001, -179.9999999, 0.0), (89.9999999, 0.5, math.pi / 2),
])  # fmt: skip
def test_simulated_fixes_round_trip_at_nmea_resolution(lat, lon, course):
    fix = _sim_fix(lat, lon, course, heading=-1.2)
    utc0 = 1_700_000_000.3
    driver = NmeaDriver(NmeaConfig(stamp="sentence"))
    got = []
    for k in range(3):
        for line in nmea_sentences(fix, utc0 + 0.1 * k, quality=4, satellites=12, hdop=0.8):
            assert line.endswith("\r\n") and line[-5:-2] == f"*{checksum(line[1:-5])}"
            got += driver.feed(line.encode("ascii"), 500.0 + 0.1 * k)
    got += driver.flush()
    assert [f.stamp for f in got] == pytest.approx([utc0, utc0 + 0.1, utc0 + 0.2], abs=1e-6)
    for out in got:
        assert out.latitude_deg == pytest.approx(lat, abs=1e-7)
        assert out.longitude_deg == pytest.approx(lon, abs=1e-7)
        assert out.altitude_m == pytest.approx(fix.altitude_m, abs=1e-3)
        assert out.speed_mps == pytest.approx(fix.speed_mps, abs=1e-3 / 3.6)
        assert math.remainder(out.course_rad - course, 2 * math.pi) == pytest.approx(0, abs=2e-5)
        assert out.heading_rad == pytest.approx(-1.2, abs=2e-5)
        assert out.horizontal_sigma_m == pytest.approx(0.021)  # from GST
        assert out.fix is True
    assert driver.stats["sentences"] == 15 and driver.stats["fixes"] == 3


def test_the_simulator_s_sentences_split_msl_and_geoid():
    line = nmea_sentences(_sim_fix(52.0, -1.0, 0.0), 0.0, 1, 7, 1.25)[0]
    fields = line.split(",")
    assert fields[0] == "$GNGGA" and fields[1] == "000000.00" and fields[6:8] == ["1", "07"]
    assert float(fields[9]) == pytest.approx(153.4567 - GEOID_SEPARATION_M, abs=1e-3)
    assert float(fields[11]) == GEOID_SEPARATION_M
    no_fix = GnssFix(0.0, "gnss_link", 52.0, -1.0, 100.0, fix=False, horizontal_sigma_m=2.5)
    bad = nmea_sentences(no_fix, 0.0, quality=4, satellites=7, hdop=1.0)
    assert bad[0].split(",")[6] == "0" and bad[1].split(",")[2] == "V"
    assert len(bad) == 4  # no heading: no HDT


def test_bad_checksums_truncations_garbage_and_unknown_sentences_are_counted():
    stream = "\r\n".join([
        GGA[:-2] + "00",  # wrong checksum
        GGA[:-3],  # no checksum
        GGA[:30],  # truncated
        UNKNOWN, GSV, BAD_FIELD, "hello, world",
        sentence("GPGGA,123519,4807.038,,01131.000,E,1,08,0.9,545.4,M,46.9,M,,").strip(),
    ]) + "\r\n"  # fmt: skip
    driver = NmeaDriver()
    data = stream.encode() + bytes([0xFF, 0xFE, 0x00, 0x24, 0x80]) + b"\n" + b"$GPGGA,\xe9\xff*00\n"
    assert driver.feed(data, 1.0) + driver.flush() == []
    s = driver.stats
    assert s["checksum"] == 1 and s["no_checksum"] == 2 and s["unknown"] == 1
    assert s["ignored"] == 1 and s["malformed"] == 2 and s["garbage"] >= 1 and s["non_ascii"] == 2
    fixes = driver.feed(f"xx{GGA}\r\n", 2.0) + driver.flush()  # a sentence after junk is kept
    assert len(fixes) == 1 and driver.stats["garbage"] >= 2
    driver.feed(b"$" + b"A" * 5000, 3.0)
    assert driver.stats["overflow"] == 1


def test_any_chunking_gives_the_same_fixes():
    lines = [GGA_DGPS, GST, VTG, GGA, RMC, HDT]
    whole, _ = _decode(lines)
    data = "".join(line + ("\n" if i % 2 else "\r\n") for i, line in enumerate(lines)).encode()
    for size in (1, 3, 7, 50, len(data)):
        driver = NmeaDriver()
        got = []
        for i in range(0, len(data), size):
            got += driver.feed(data[i : i + size], 100.0)
        assert got + driver.flush() == whole
    assert len(whole) == 2


def test_an_epoch_is_emitted_when_its_window_passes():
    driver = NmeaDriver()
    assert driver.feed(GGA + "\r\n", 10.0) == []
    assert driver.feed(b"", 10.1) == []
    assert len(driver.feed(b"", 10.25)) == 1


def test_sentence_stamps_take_the_arrival_s_date_across_midnight():
    driver = NmeaDriver(NmeaConfig(stamp="sentence"))
    line = "$GNGGA,235959.90,5204.7160000,N,00101.0140000,W,1,09,1.0,100.0,M,47.0,M,,*64\r\n"
    midnight = datetime(2024, 1, 2, tzinfo=timezone.utc).timestamp()
    (fix,) = driver.feed(line, midnight + 0.05) + driver.flush()  # arrived just after midnight
    assert fix.stamp == pytest.approx(midnight - 0.1, abs=1e-6)


def test_config_ranges():
    for bad in ({"sigma_gps_m": 0.0}, {"stamp": "gps"}, {"min_quality": "good"},
                {"latency_s": -0.1}, {"epoch_window_s": math.nan}, {"frame_id": ""}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            NmeaConfig(**bad)
    assert parse_source("serial:/dev/ttyUSB0?baud=115200") == ("serial", "/dev/ttyUSB0", 115200)
    assert parse_source("udp://0.0.0.0:10110") == ("udp", "0.0.0.0", 10110)
    for bad in ("serial:/dev/ttyUSB0?baud=fast", "tcp://host", "http://x:1", "udp://:5"):
        with pytest.raises(ValueError, match="GNSS source"):
            parse_source(bad)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=120),
                          st.sampled_from([GGA, RMC, VTG, HDT, GST, GGA_DGPS, GGA_EMPTY,
                                           BAD_FIELD, "\r\n", "$", "*47"]).map(str.encode)),
                max_size=30),
       st.lists(st.integers(1, 64), min_size=1, max_size=8))  # fmt: skip
def test_random_bytes_in_random_chunks_never_raise_nor_give_a_non_finite_position(parts, sizes):
    data = b"".join(parts)
    driver = NmeaDriver()
    fixes, i, k = [], 0, 0
    while i < len(data):
        n = sizes[k % len(sizes)]
        fixes += driver.feed(data[i : i + n], 1.0 + 0.01 * k)
        i, k = i + n, k + 1
    fixes += driver.flush()
    for fix in fixes:
        assert math.isfinite(fix.latitude_deg) and math.isfinite(fix.longitude_deg)
        assert abs(fix.latitude_deg) <= 90.0 and abs(fix.longitude_deg) <= 180.0


def _epochs(n: int) -> list[list[str]]:
    fix = _sim_fix(52.0786, -1.0169, 1.0)
    return [nmea_sentences(fix, 1_700_000_000.0 + 0.1 * k, 4, 12, 0.8) for k in range(n)]


def _wait_for(predicate, timeout_s: float = 2.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not predicate():
        time.sleep(0.01)
    return predicate()


def test_the_udp_reader_receives_epochs():
    got: list[GnssFix] = []
    with NmeaReader("udp://127.0.0.1:0", NmeaDriver(), got.append) as reader:
        target = reader.address
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for k, epoch in enumerate(_epochs(4)):
                for line in epoch:  # one sentence a datagram, as the wire-mode simulator sends
                    tx.sendto((line if k % 2 else line.rstrip()).encode(), target)  # CRLF or not
                time.sleep(0.01)
            assert _wait_for(lambda: len(got) == 4)
    assert all(f.fix and f.speed_mps == pytest.approx(12.3456, abs=1e-3) for f in got)
    assert reader.stats["fixes"] == 4 and reader.stats["checksum"] == 0


def test_the_tcp_reader_reconnects():
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    got: list[GnssFix] = []

    def serve() -> None:
        for batch in (_epochs(2), _epochs(3)[2:]):
            conn, _ = server.accept()
            with conn:
                conn.sendall("".join(line for epoch in batch for line in epoch).encode())
                time.sleep(0.3)  # the epochs' windows pass before the server hangs up

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    driver = NmeaDriver(NmeaConfig(stamp="sentence"))
    reader = NmeaReader(f"tcp://127.0.0.1:{port}", driver, got.append, reconnect_s=0.05)
    with reader:
        assert _wait_for(lambda: len(got) == 3, 3.0)
    thread.join(timeout=2.0)
    server.close()
    assert reader.stats["connects"] >= 2 and reader.stats["read_errors"] >= 1
    assert len({f.stamp for f in got}) == 3


def test_a_missing_serial_port_is_a_clear_error_at_start():
    reader = NmeaReader("serial:/dev/ttyFSAI-none?baud=9600", NmeaDriver(), print)
    with pytest.raises(OSError, match="/dev/ttyFSAI-none"):
        reader.start()
    assert abs(KNOT_MPS - 0.514444) < 1e-6
