//! The serial transport under every hardware driver: a tty in raw mode, non-blocking, with
//! exactly the line settings of its device (devices.md §0.8).
//!
//! Invariants: `read_available` and `write_frame` never block and never allocate. A write
//! that is short or would block is an error (devices.md §0.1: a device fault, never retried
//! within the tick), and so is any I/O error; a hang-up is [`TransportError::Gone`]. Opening
//! may block briefly (the kernel's open and `tcsetattr`).

use std::os::fd::{AsFd, OwnedFd};
use std::path::Path;

use nix::errno::Errno;
use nix::fcntl::OFlag;
use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::stat::Mode;
use nix::sys::termios::{self, BaudRate, ControlFlags, SetArg};

/// Parity of a serial line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parity {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
}

/// The exact line settings of one device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineSettings {
    /// Baud rate [bit/s].
    pub baud: u32,
    /// Parity.
    pub parity: Parity,
    /// Stop bits (1 or 2).
    pub stop_bits: u8,
    /// RTS/CTS hardware flow control.
    pub rts_cts: bool,
}

/// RehaStim (SM1): 115200 8N2, RTS/CTS (devices.md §1.1).
pub const SM1_LINE: LineSettings = LineSettings {
    baud: 115_200,
    parity: Parity::None,
    stop_bits: 2,
    rts_cts: true,
};
/// RehaStim2 (SM2): 460800 8E1, no flow control (devices.md §2.1).
pub const SM2_LINE: LineSettings = LineSettings {
    baud: 460_800,
    parity: Parity::Even,
    stop_bits: 1,
    rts_cts: false,
};
/// RehaMove3 (SM3): 3 Mbaud 8N2, RTS/CTS (devices.md §3.1).
pub const SM3_LINE: LineSettings = LineSettings {
    baud: 3_000_000,
    parity: Parity::None,
    stop_bits: 2,
    rts_cts: true,
};

/// A serial goniometer: 8N1 at the configured baud, no flow control (devices.md §4.2).
#[must_use]
pub fn gonio_line(baud: u32) -> LineSettings {
    LineSettings {
        baud,
        parity: Parity::None,
        stop_bits: 1,
        rts_cts: false,
    }
}

/// Why the transport failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TransportError {
    /// The baud rate has no termios constant on this platform.
    #[error("baud rate {0} is not supported by the serial driver")]
    UnsupportedBaud(u32),
    /// Opening or configuring the port failed.
    #[error("cannot open or configure the port: {0}")]
    Open(Errno),
    /// The port vanished (hang-up, or an I/O error).
    #[error("the port vanished ({0})")]
    Gone(Errno),
    /// A write was short or would have blocked.
    #[error("a write was short or would have blocked ({written} of {len} bytes)")]
    ShortWrite {
        /// Bytes the kernel took.
        written: usize,
        /// Bytes of the frame.
        len: usize,
    },
}

fn baud_rate(baud: u32) -> Result<BaudRate, TransportError> {
    Ok(match baud {
        9_600 => BaudRate::B9600,
        19_200 => BaudRate::B19200,
        38_400 => BaudRate::B38400,
        57_600 => BaudRate::B57600,
        115_200 => BaudRate::B115200,
        230_400 => BaudRate::B230400,
        460_800 => BaudRate::B460800,
        500_000 => BaudRate::B500000,
        921_600 => BaudRate::B921600,
        1_000_000 => BaudRate::B1000000,
        2_000_000 => BaudRate::B2000000,
        3_000_000 => BaudRate::B3000000,
        other => return Err(TransportError::UnsupportedBaud(other)),
    })
}

/// Raw mode with exactly `line` (8 data bits, parity, stop bits, flow control, speed).
fn apply_line(t: &mut termios::Termios, line: LineSettings, speed: BaudRate) -> nix::Result<()> {
    termios::cfmakeraw(t);
    let c = &mut t.control_flags;
    c.remove(ControlFlags::CSIZE | ControlFlags::PARENB | ControlFlags::PARODD);
    c.insert(ControlFlags::CS8 | ControlFlags::CREAD | ControlFlags::CLOCAL);
    c.set(ControlFlags::PARENB, line.parity == Parity::Even);
    c.set(ControlFlags::CSTOPB, line.stop_bits == 2);
    c.set(ControlFlags::CRTSCTS, line.rts_cts);
    // Non-blocking reads return what is there: no minimum, no inter-byte timer.
    t.control_chars[termios::SpecialCharacterIndices::VMIN as usize] = 0;
    t.control_chars[termios::SpecialCharacterIndices::VTIME as usize] = 0;
    termios::cfsetspeed(t, speed)
}

/// An open serial port.
#[derive(Debug)]
pub struct SerialPort {
    fd: OwnedFd,
}

impl SerialPort {
    /// Open `path` non-blocking and apply `line` in raw mode.
    pub fn open(path: &Path, line: LineSettings) -> Result<Self, TransportError> {
        let flags = OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK | OFlag::O_CLOEXEC;
        let fd = nix::fcntl::open(path, flags, Mode::empty()).map_err(TransportError::Open)?;
        Self::from_fd(fd, line)
    }

    /// Take an already open tty (a pseudo-terminal in tests) and apply `line`.
    pub fn from_fd(fd: OwnedFd, line: LineSettings) -> Result<Self, TransportError> {
        let speed = baud_rate(line.baud)?;
        let fl =
            nix::fcntl::fcntl(&fd, nix::fcntl::FcntlArg::F_GETFL).map_err(TransportError::Open)?;
        let nonblock = OFlag::from_bits_truncate(fl) | OFlag::O_NONBLOCK;
        nix::fcntl::fcntl(&fd, nix::fcntl::FcntlArg::F_SETFL(nonblock))
            .map_err(TransportError::Open)?;
        let mut t = termios::tcgetattr(&fd).map_err(TransportError::Open)?;
        apply_line(&mut t, line, speed).map_err(TransportError::Open)?;
        termios::tcsetattr(&fd, SetArg::TCSANOW, &t).map_err(TransportError::Open)?;
        termios::tcflush(&fd, termios::FlushArg::TCIOFLUSH).map_err(TransportError::Open)?;
        Ok(Self { fd })
    }

    /// Read what has arrived into `buf` without blocking; 0 when nothing is there.
    pub fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, TransportError> {
        if buf.is_empty() {
            return Ok(0);
        }
        match nix::unistd::read(&self.fd, buf) {
            Ok(0) => {
                // A non-blocking tty read of 0 bytes with VMIN 0 is "nothing", unless the
                // line hung up.
                if self.hung_up() {
                    Err(TransportError::Gone(Errno::EIO))
                } else {
                    Ok(0)
                }
            }
            Ok(n) => Ok(n),
            Err(Errno::EAGAIN | Errno::EINTR) => Ok(0),
            Err(e) => Err(TransportError::Gone(e)),
        }
    }

    fn hung_up(&self) -> bool {
        let mut fds = [PollFd::new(self.fd.as_fd(), PollFlags::POLLIN)];
        match nix::poll::poll(&mut fds, PollTimeout::ZERO) {
            Ok(_) => fds[0]
                .revents()
                .is_some_and(|r| r.intersects(PollFlags::POLLHUP | PollFlags::POLLERR)),
            Err(_) => true,
        }
    }

    /// Write one whole frame without blocking; a short write or `EAGAIN` is an error.
    pub fn write_frame(&mut self, frame: &[u8]) -> Result<(), TransportError> {
        match nix::unistd::write(&self.fd, frame) {
            Ok(n) if n == frame.len() => Ok(()),
            Ok(written) => Err(TransportError::ShortWrite {
                written,
                len: frame.len(),
            }),
            Err(Errno::EAGAIN) => Err(TransportError::ShortWrite {
                written: 0,
                len: frame.len(),
            }),
            Err(e) => Err(TransportError::Gone(e)),
        }
    }

    /// Wait until input is readable or `timeout_ms` passed (opening and handshakes only,
    /// never from the rt loop).
    pub fn wait_readable(&self, timeout_ms: u16) -> bool {
        let mut fds = [PollFd::new(self.fd.as_fd(), PollFlags::POLLIN)];
        matches!(nix::poll::poll(&mut fds, PollTimeout::from(timeout_ms)), Ok(n) if n > 0)
    }

    /// A duplicate of the port fd, for the main thread's last-resort Stop (devices.md §5.5).
    pub fn duplicate(&self) -> Result<OwnedFd, TransportError> {
        nix::unistd::dup(&self.fd).map_err(TransportError::Open)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pty() -> (OwnedFd, OwnedFd) {
        let p = nix::pty::openpty(None, None).expect("openpty");
        (p.master, p.slave)
    }

    #[test]
    fn reads_nothing_without_blocking_and_moves_whole_frames() {
        let (master, slave) = pty();
        let mut port = SerialPort::from_fd(slave, SM2_LINE).expect("configure pty");
        let mut buf = [0u8; 16];
        assert_eq!(port.read_available(&mut buf), Ok(0));
        port.write_frame(&[0xF0, 0x0F]).expect("write");
        let mut got = [0u8; 4];
        assert!(nix::unistd::read(&master, &mut got).expect("read master") == 2);
        nix::unistd::write(&master, &[1, 2, 3]).expect("write master");
        assert!(port.wait_readable(1000));
        assert_eq!(port.read_available(&mut buf), Ok(3));
        assert_eq!(buf[..3], [1, 2, 3]);
    }

    #[test]
    fn the_line_settings_are_applied_exactly() {
        for line in [SM1_LINE, SM2_LINE, SM3_LINE, gonio_line(115_200)] {
            let (_master, slave) = pty();
            let port = SerialPort::from_fd(slave, line).expect("configure pty");
            // What the pty kept (a pty has no hardware flow control to keep)...
            let t = termios::tcgetattr(&port.fd).expect("tcgetattr");
            assert_eq!(
                termios::cfgetospeed(&t),
                baud_rate(line.baud).expect("rate")
            );
            // ... and what fesd asks a real tty for.
            let mut t = t;
            apply_line(&mut t, line, baud_rate(line.baud).expect("rate")).expect("apply");
            let c = t.control_flags;
            assert!(c.contains(ControlFlags::CS8));
            assert_eq!(
                c.contains(ControlFlags::PARENB),
                line.parity == Parity::Even
            );
            assert_eq!(c.contains(ControlFlags::CSTOPB), line.stop_bits == 2);
            assert_eq!(c.contains(ControlFlags::CRTSCTS), line.rts_cts);
            assert_eq!(
                termios::cfgetospeed(&t),
                baud_rate(line.baud).expect("rate")
            );
        }
        assert_eq!(
            baud_rate(12_345),
            Err(TransportError::UnsupportedBaud(12_345))
        );
    }

    #[test]
    fn a_vanished_peer_is_gone() {
        let (master, slave) = pty();
        let mut port = SerialPort::from_fd(slave, SM2_LINE).expect("configure pty");
        drop(master);
        let mut buf = [0u8; 8];
        assert!(matches!(
            port.read_available(&mut buf),
            Err(TransportError::Gone(_))
        ));
    }
}
