//! Dynamixel Protocol 2.0, both sides of the wire: the packet framing with its CRC-16 and byte
//! stuffing ([`packet`]), the X-series control table ([`table`]) and a bus master over any
//! serial port ([`bus`]). The RX200 driver uses the master; the fake servo bus parses the same
//! packets as servos do. One codec serves both so that the fuzzed decoder is the one that ships.

pub mod bus;
pub mod crc;
pub mod packet;
pub mod table;
