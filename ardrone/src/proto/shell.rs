//! The drone's telnet shell (TCP 23), sans-IO: BusyBox's telnetd, a root shell
//! with no login. [`Shell`] strips the telnet negotiation (refusing every
//! option), sends each command followed by an `echo` of a marker and its exit
//! status, and knows where one command's output ends by that marker, not by
//! guessing at prompts. [`WifiJoin`] is what the shell is used for: the recipe
//! the AR.Drone community uses to make a drone leave its own access point and
//! join an open network, so that several drones share one network with the
//! ground station.

use std::collections::VecDeque;
use std::net::Ipv4Addr;

const IAC: u8 = 255;
const DONT: u8 = 254;
const DO: u8 = 253;
const WONT: u8 = 252;
const WILL: u8 = 251;
const SB: u8 = 250;
const SE: u8 = 240;

/// What a marker line starts with; the rest is the command's number and status.
const MARK: &str = "@@mrocs";

/// One command's end.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ran {
    /// The number [`Shell::run`] gave it.
    pub id: u32,
    pub status: i32,
    /// What it printed (the terminal's echo of the command line left out).
    pub output: String,
}

/// Telnet negotiation state between pushes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Telnet {
    Data,
    Iac,
    Option(u8),
    Sub,
    SubIac,
}

/// A shell session over telnet.
#[derive(Debug)]
pub struct Shell {
    telnet: Telnet,
    line: Vec<u8>,
    output: String,
    next: u32,
    running: VecDeque<(u32, String)>,
}

impl Default for Shell {
    fn default() -> Self {
        Self::new()
    }
}

impl Shell {
    pub fn new() -> Self {
        Self {
            telnet: Telnet::Data,
            line: Vec::new(),
            output: String::new(),
            next: 1,
            running: VecDeque::new(),
        }
    }

    /// The bytes that run `command` (one line), and its number.
    pub fn run(&mut self, command: &str) -> (u32, Vec<u8>) {
        debug_assert!(!command.contains('\n'), "one command, one line");
        let id = self.next;
        self.next += 1;
        self.running.push_back((id, command.to_owned()));
        let text = format!("{command}\necho {MARK} {id} $?\n");
        (id, text.into_bytes())
    }

    /// Takes in what the drone sent: the bytes to answer (refusals of the
    /// options it offers) and every command that finished.
    pub fn push(&mut self, bytes: &[u8]) -> (Vec<u8>, Vec<Ran>) {
        let mut reply = Vec::new();
        let mut done = Vec::new();
        for &b in bytes {
            self.telnet = match (self.telnet, b) {
                (Telnet::Data, IAC) => Telnet::Iac,
                (Telnet::Data, b) => {
                    self.byte(b, &mut done);
                    Telnet::Data
                }
                (Telnet::Iac, IAC) => {
                    self.byte(IAC, &mut done);
                    Telnet::Data
                }
                (Telnet::Iac, DO | DONT | WILL | WONT) => Telnet::Option(b),
                (Telnet::Iac, SB) => Telnet::Sub,
                (Telnet::Iac, _) => Telnet::Data,
                (Telnet::Option(verb), option) => {
                    // Nothing is wanted: a plain stream of bytes both ways.
                    match verb {
                        DO => reply.extend([IAC, WONT, option]),
                        WILL => reply.extend([IAC, DONT, option]),
                        _ => {}
                    }
                    Telnet::Data
                }
                (Telnet::Sub, IAC) => Telnet::SubIac,
                (Telnet::Sub, _) => Telnet::Sub,
                (Telnet::SubIac, SE) => Telnet::Data,
                (Telnet::SubIac, _) => Telnet::Sub,
            };
        }
        (reply, done)
    }

    fn byte(&mut self, b: u8, done: &mut Vec<Ran>) {
        match b {
            b'\n' => {
                let line = String::from_utf8_lossy(&self.line)
                    .trim_end_matches('\r')
                    .to_owned();
                self.line.clear();
                self.line_done(&line, done);
            }
            0 => {}
            b => self.line.push(b),
        }
    }

    fn line_done(&mut self, line: &str, done: &mut Vec<Ran>) {
        // The prompt comes before the terminal's echo of what was typed.
        let line = line.strip_prefix("# ").unwrap_or(line);
        let Some(&(id, ref command)) = self.running.front() else {
            return;
        };
        let marker = line
            .strip_prefix(MARK)
            .and_then(|rest| rest.trim().split_once(' '))
            .and_then(|(n, status)| Some((n.parse::<u32>().ok()?, status.parse::<i32>().ok()?)));
        match marker {
            Some((n, status)) if n == id => {
                self.running.pop_front();
                done.push(Ran {
                    id,
                    status,
                    output: std::mem::take(&mut self.output),
                });
            }
            _ if line == command || line.starts_with(&format!("echo {MARK} ")) => {}
            _ => {
                self.output.push_str(line);
                self.output.push('\n');
            }
        }
    }
}

/// Why a join is refused before anything is sent.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum JoinRefused {
    #[error(
        "the network name must be 1 to 32 printable characters without quotes, `\\` or `$` (got {0:?})"
    )]
    Ssid(String),
    #[error("{0} is not a netmask (its one bits must come first)")]
    Netmask(Ipv4Addr),
    #[error("{address} is the network's own or broadcast address for {netmask}")]
    Address {
        address: Ipv4Addr,
        netmask: Ipv4Addr,
    },
    #[error("no network named {0:?} is in the drone's range")]
    NotInRange(String),
    #[error(
        "{ssid:?} is encrypted ({how}): the AR.Drone 2.0's firmware joins open networks only; \
         give the drones an open network of their own"
    )]
    Encrypted { ssid: String, how: &'static str },
}

/// A drone to move from its own access point onto the open network `ssid`, at
/// a fixed address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WifiJoin {
    pub ssid: String,
    pub address: Ipv4Addr,
    pub netmask: Ipv4Addr,
    /// Rejoin after every boot (see [`WifiJoin::persist_commands`]).
    pub persist: bool,
}

/// Where the persistent join lives on the drone, and what starts it.
pub const BOOT_SCRIPT: &str = "/data/mrocs-wifi.sh";
pub const WIFI_SETUP: &str = "/bin/wifi_setup.sh";

/// The command that lists the networks in range.
pub const SCAN: &str = "iwlist ath0 scanning";

impl WifiJoin {
    pub fn new(
        ssid: &str,
        address: Ipv4Addr,
        netmask: Ipv4Addr,
        persist: bool,
    ) -> Result<Self, JoinRefused> {
        let plain = |c: char| c.is_ascii_graphic() || c == ' ';
        if ssid.is_empty()
            || ssid.len() > 32
            || !ssid.chars().all(plain)
            || ssid.contains(['"', '\'', '\\', '$', '`'])
        {
            return Err(JoinRefused::Ssid(ssid.to_owned()));
        }
        let bits = u32::from(netmask);
        if bits.leading_ones() + bits.trailing_zeros() != 32 || bits == 0 {
            return Err(JoinRefused::Netmask(netmask));
        }
        let host = u32::from(address) & !bits;
        if bits != u32::MAX && (host == 0 || host == !bits) {
            return Err(JoinRefused::Address { address, netmask });
        }
        Ok(Self {
            ssid: ssid.to_owned(),
            address,
            netmask,
            persist,
        })
    }

    /// Checks `iwlist ath0 scanning`'s output: the network is there and open.
    pub fn check_scan(&self, scan: &str) -> Result<(), JoinRefused> {
        let cell = scan
            .split("Cell ")
            .skip(1)
            .find(|cell| cell.contains(&format!("ESSID:\"{}\"", self.ssid)))
            .ok_or_else(|| JoinRefused::NotInRange(self.ssid.clone()))?;
        if cell.contains("Encryption key:on") {
            let how = if cell.contains("WPA2") || cell.contains("802.11i") {
                "WPA2"
            } else if cell.contains("WPA") {
                "WPA"
            } else {
                "WEP"
            };
            return Err(JoinRefused::Encrypted {
                ssid: self.ssid.clone(),
                how,
            });
        }
        Ok(())
    }

    /// The lines that make the drone join, as a shell script: stop its own
    /// DHCP server, leave access-point mode, join, take the address.
    pub fn script(&self) -> Vec<String> {
        vec![
            "killall udhcpd".to_owned(),
            "ifconfig ath0 down".to_owned(),
            format!(
                "iwconfig ath0 mode managed essid \"{}\" ap any channel auto commit",
                self.ssid
            ),
            format!("ifconfig ath0 {} netmask {} up", self.address, self.netmask),
        ]
    }

    /// The command that joins: in the background a second later, so that it
    /// still answers before the drone's access point (and this shell's link)
    /// goes.
    pub fn join_command(&self) -> String {
        format!("(sleep 1; {}) > /dev/null 2>&1 &", self.script().join("; "))
    }

    /// The commands that make the join survive a boot: the script on `/data`,
    /// started from the drone's own Wi-Fi set-up. Run them once the drone
    /// answers on its new network, so that a join that failed is undone by
    /// reconnecting the battery, not repeated at every boot.
    pub fn persist_commands(&self) -> Vec<String> {
        let mut lines = vec![
            "'#!/bin/sh'".to_owned(),
            "'# written by mrocs wifi join'".to_owned(),
        ];
        lines.extend(self.script().iter().map(|l| format!("'{l}'")));
        vec![
            format!("printf '%s\\n' {} > {BOOT_SCRIPT}", lines.join(" ")),
            format!("chmod +x {BOOT_SCRIPT}"),
            format!("grep -q {BOOT_SCRIPT} {WIFI_SETUP} || echo '{BOOT_SCRIPT} &' >> {WIFI_SETUP}"),
        ]
    }
}

/// The commands that undo a persistent join (the drone is its own access
/// point again from its next boot).
pub fn forget_commands() -> Vec<String> {
    vec![
        format!("sed -i '\\#{BOOT_SCRIPT}#d' {WIFI_SETUP}"),
        format!("rm -f {BOOT_SCRIPT}"),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn mask(s: &str) -> Ipv4Addr {
        s.parse().unwrap()
    }

    #[test]
    fn commands_end_at_their_markers_whatever_the_echo_and_the_negotiation() {
        let mut shell = Shell::new();
        // BusyBox offers to echo and suppress go-ahead; both are refused.
        let (reply, done) = shell.push(&[IAC, WILL, 1, IAC, DO, 31, IAC, SB, 24, 1, IAC, SE]);
        assert_eq!(reply, vec![IAC, DONT, 1, IAC, WONT, 31]);
        assert!(done.is_empty());
        let (id, sent) = shell.run("iwlist ath0 scanning");
        assert_eq!(
            String::from_utf8(sent).unwrap(),
            "iwlist ath0 scanning\necho @@mrocs 1 $?\n"
        );
        // The terminal echoes the lines, then the output, in awkward pieces.
        let answer = "# iwlist ath0 scanning\r\nath0  Scan completed :\r\n  Cell 01 - ESSID:\"x\"\r\n# echo @@mrocs 1 $?\r\n@@mrocs 1 0\r\n# ";
        let mut all = Vec::new();
        for piece in answer.as_bytes().chunks(5) {
            all.extend(shell.push(piece).1);
        }
        assert_eq!(
            all,
            vec![Ran {
                id,
                status: 0,
                output: "ath0  Scan completed :\n  Cell 01 - ESSID:\"x\"\n".into()
            }]
        );
        let (id, _) = shell.run("false");
        let (_, done) = shell.push(b"false\r\necho @@mrocs 2 $?\r\n@@mrocs 2 1\r\n");
        assert_eq!(
            done,
            vec![Ran {
                id,
                status: 1,
                output: String::new()
            }]
        );
    }

    #[test]
    fn a_join_is_checked_before_anything_is_sent() {
        let ok = WifiJoin::new("field", mask("127.0.50.11"), mask("255.255.255.0"), false);
        assert!(ok.is_ok());
        for bad in [
            "",
            "a\"b",
            "$(reboot)",
            "x`id`",
            "it's",
            &"n".repeat(33),
            "tab\there",
        ] {
            assert!(
                matches!(
                    WifiJoin::new(bad, mask("127.0.0.12"), mask("255.0.0.0"), false),
                    Err(JoinRefused::Ssid(_))
                ),
                "{bad:?}"
            );
        }
        assert!(matches!(
            WifiJoin::new("f", mask("127.0.0.12"), mask("255.0.255.0"), false),
            Err(JoinRefused::Netmask(_))
        ));
        for address in ["127.0.50.0", "127.0.50.255"] {
            assert!(matches!(
                WifiJoin::new("f", mask(address), mask("255.255.255.0"), false),
                Err(JoinRefused::Address { .. })
            ));
        }
    }

    #[test]
    fn open_networks_in_range_pass_and_encrypted_or_absent_ones_do_not() {
        let scan = "ath0      Scan completed :\n\
            Cell 01 - Address: 00:11:22:33:44:55\n  ESSID:\"field\"\n  Encryption key:off\n\
            Cell 02 - Address: 00:11:22:33:44:66\n  ESSID:\"home\"\n  Encryption key:on\n  IE: IEEE 802.11i/WPA2 Version 1\n\
            Cell 03 - Address: 00:11:22:33:44:77\n  ESSID:\"old\"\n  Encryption key:on\n";
        let join = |ssid: &str| {
            WifiJoin::new(ssid, mask("127.0.0.12"), mask("255.255.255.0"), false).unwrap()
        };
        assert_eq!(join("field").check_scan(scan), Ok(()));
        let err = join("home").check_scan(scan).unwrap_err();
        assert!(
            err.to_string().contains("WPA2") && err.to_string().contains("open networks only"),
            "{err}"
        );
        assert!(matches!(
            join("old").check_scan(scan),
            Err(JoinRefused::Encrypted { how: "WEP", .. })
        ));
        assert_eq!(
            join("gone").check_scan(scan),
            Err(JoinRefused::NotInRange("gone".into()))
        );
        // A name that is only a prefix of another's is not it.
        assert!(join("fiel").check_scan(scan).is_err());
    }

    #[test]
    fn the_join_runs_in_the_background_and_persists_through_a_boot_script() {
        let join =
            WifiJoin::new("field", mask("127.0.50.11"), mask("255.255.255.0"), true).unwrap();
        assert_eq!(
            join.join_command(),
            "(sleep 1; killall udhcpd; ifconfig ath0 down; iwconfig ath0 mode managed essid \"field\" ap any channel auto commit; ifconfig ath0 127.0.50.11 netmask 255.255.255.0 up) > /dev/null 2>&1 &"
        );
        let commands = join.persist_commands();
        assert!(
            commands[0].starts_with("printf '%s\\n' '#!/bin/sh'")
                && commands[0].ends_with("> /data/mrocs-wifi.sh"),
            "{}",
            commands[0]
        );
        assert!(commands[2].contains(">> /bin/wifi_setup.sh"));
        assert!(forget_commands()[0].contains("/bin/wifi_setup.sh"));
    }

    proptest! {
        /// Whatever the drone sends, the session neither panics nor reports a
        /// command it was not asked to run.
        #[test]
        fn any_bytes_are_taken_in(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let mut shell = Shell::new();
            let (id, _) = shell.run("true");
            let (_, done) = shell.push(&bytes);
            prop_assert!(done.iter().all(|r| r.id == id));
        }
    }
}
