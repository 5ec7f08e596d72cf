//! The simulated drone's telnet shell, sans-IO: just the commands a ground
//! station sends to move a drone onto another network (`ardrone::proto::shell`),
//! each answered as BusyBox would, and every other command `not found`. The
//! terminal echoes what is typed and prompts with `# `, as the real one does.

use std::collections::BTreeMap;
use std::net::Ipv4Addr;

/// A Wi-Fi network in the simulated drones' range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Network {
    pub ssid: String,
    pub security: Security,
    /// The ground station is on it too: a drone that joins it answers there
    /// (on its new loopback address). One that joins another is gone.
    pub reachable: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Security {
    Open,
    Wep,
    Wpa2,
}

impl Network {
    /// What the simulated field has by default: the drones' own open network,
    /// a home network with WPA2, and an open network the ground station is not
    /// on.
    pub fn defaults() -> Vec<Self> {
        vec![
            Self {
                ssid: "mrocs-field".into(),
                security: Security::Open,
                reachable: true,
            },
            Self {
                ssid: "home".into(),
                security: Security::Wpa2,
                reachable: false,
            },
            Self {
                ssid: "elsewhere".into(),
                security: Security::Open,
                reachable: false,
            },
        ]
    }
}

/// What the shell asks of the simulator.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Effect {
    /// A second from now, the drone leaves its access point for `ssid` at
    /// `address`.
    Join { ssid: String, address: Ipv4Addr },
}

/// One drone's shell and the files it keeps on `/data` and `/bin`.
#[derive(Debug, Clone)]
pub struct ShellEmulator {
    networks: Vec<Network>,
    files: BTreeMap<String, String>,
    status: i32,
    /// Joined since the last boot: `ifconfig` and `iwconfig` of the join.
    managed: Option<String>,
}

impl ShellEmulator {
    pub fn new(networks: Vec<Network>) -> Self {
        let mut files = BTreeMap::new();
        files.insert(
            "/bin/wifi_setup.sh".to_owned(),
            "#!/bin/sh\n# the drone's own access point\n".to_owned(),
        );
        Self {
            networks,
            files,
            status: 0,
            managed: None,
        }
    }

    pub fn file(&self, path: &str) -> Option<&str> {
        self.files.get(path).map(String::as_str)
    }

    /// What the shell prints on connecting.
    pub fn banner(&self) -> String {
        "\r\n\r\nBusyBox v1.14.0 () built-in shell (ash)\r\n\r\n# ".to_owned()
    }

    /// Runs one line typed at the prompt: what the terminal shows (the echo
    /// of the line, the output, the next prompt) and what the drone does.
    pub fn line(&mut self, line: &str) -> (String, Option<Effect>) {
        let line = line.trim_end_matches(['\r', '\n']);
        let (output, effect) = self.execute(line.trim());
        let mut shown = format!("{line}\r\n");
        for l in output.lines() {
            shown.push_str(l);
            shown.push_str("\r\n");
        }
        shown.push_str("# ");
        (shown, effect)
    }

    fn execute(&mut self, command: &str) -> (String, Option<Effect>) {
        let (status, output, effect) = self.command(command);
        // `echo ... $?` reports the status of the command before it.
        if !command.starts_with("echo ") {
            self.status = status;
        }
        (output, effect)
    }

    fn command(&mut self, command: &str) -> (i32, String, Option<Effect>) {
        if command.is_empty() {
            return (self.status, String::new(), None);
        }
        if let Some(words) = command.strip_prefix("echo ") {
            return (0, words.replace("$?", &self.status.to_string()), None);
        }
        if command == ardrone::proto::shell::SCAN {
            return (0, self.scan(), None);
        }
        if let Some(inner) = command
            .strip_prefix("(sleep 1; ")
            .and_then(|c| c.strip_suffix(") > /dev/null 2>&1 &"))
        {
            let script = match self.files.get(inner) {
                Some(file) => file.clone(),
                None => inner.replace("; ", "\n"),
            };
            return (0, String::new(), self.join(&script));
        }
        if let Some((args, path)) = command
            .strip_prefix("printf '%s\\n' ")
            .and_then(|c| c.rsplit_once(" > "))
        {
            let lines: Vec<&str> = args.split("' '").map(|a| a.trim_matches('\'')).collect();
            self.files.insert(path.to_owned(), lines.join("\n") + "\n");
            return (0, String::new(), None);
        }
        if let Some(path) = command.strip_prefix("chmod +x ") {
            return self.exists(path);
        }
        if let Some(path) = command.strip_prefix("rm -f ") {
            self.files.remove(path);
            return (0, String::new(), None);
        }
        if let Some((test, append)) = command.split_once(" || ") {
            return self.grep_or_append(test, append);
        }
        if let Some((pattern, path)) = command
            .strip_prefix("sed -i '\\#")
            .and_then(|rest| rest.split_once("#d' "))
        {
            let Some(file) = self.files.get_mut(path) else {
                return (1, format!("sed: {path}: No such file or directory"), None);
            };
            *file = file
                .lines()
                .filter(|l| !l.contains(pattern))
                .map(|l| format!("{l}\n"))
                .collect();
            return (0, String::new(), None);
        }
        let name = command.split_whitespace().next().unwrap_or(command);
        (127, format!("-sh: {name}: not found"), None)
    }

    fn exists(&self, path: &str) -> (i32, String, Option<Effect>) {
        if self.files.contains_key(path) {
            (0, String::new(), None)
        } else {
            (1, format!("chmod: {path}: No such file or directory"), None)
        }
    }

    /// `grep -q NEEDLE FILE || echo 'LINE' >> FILE`
    fn grep_or_append(&mut self, test: &str, append: &str) -> (i32, String, Option<Effect>) {
        let grep = test
            .strip_prefix("grep -q ")
            .and_then(|t| t.split_once(' '));
        let echo = append
            .strip_prefix("echo '")
            .and_then(|a| a.split_once("' >> "));
        match (grep, echo) {
            (Some((needle, file)), Some((line, target))) if file == target => {
                let text = self.files.entry(file.to_owned()).or_default();
                if !text.contains(needle) {
                    text.push_str(line);
                    text.push('\n');
                }
                (0, String::new(), None)
            }
            _ => (2, "-sh: syntax error".into(), None),
        }
    }

    /// `iwlist ath0 scanning`, in the format of wireless-tools.
    fn scan(&self) -> String {
        let mut out = "ath0      Scan completed :\n".to_owned();
        for (i, n) in self.networks.iter().enumerate() {
            out.push_str(&format!(
                "          Cell {:02} - Address: 02:00:00:00:00:{:02X}\n                    ESSID:\"{}\"\n                    Mode:Master\n                    Channel:{}\n                    Encryption key:{}\n",
                i + 1,
                i + 1,
                n.ssid,
                1 + 5 * (i % 3),
                if n.security == Security::Open { "off" } else { "on" },
            ));
            if n.security == Security::Wpa2 {
                out.push_str("                    IE: IEEE 802.11i/WPA2 Version 1\n");
            }
        }
        out
    }

    /// The join script's lines, as the drone would run them: the join happens
    /// only when it names an open network in range and an address.
    fn join(&mut self, script: &str) -> Option<Effect> {
        let mut ssid = None;
        let mut address = None;
        for line in script.lines() {
            let words: Vec<&str> = line.split_whitespace().collect();
            match words.as_slice() {
                ["iwconfig", "ath0", "mode", "managed", "essid", name, ..] => {
                    ssid = Some(name.trim_matches('"').to_owned());
                }
                ["ifconfig", "ath0", a, "netmask", _, "up"] => address = a.parse().ok(),
                _ => {}
            }
        }
        let (ssid, address) = (ssid?, address?);
        let open = self
            .networks
            .iter()
            .any(|n| n.ssid == ssid && n.security == Security::Open);
        open.then(|| {
            self.managed = Some(ssid.clone());
            Effect::Join { ssid, address }
        })
    }

    /// The network `ssid`, if in range.
    pub fn network(&self, ssid: &str) -> Option<&Network> {
        self.networks.iter().find(|n| n.ssid == ssid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardrone::proto::shell::{Shell, WifiJoin, forget_commands};

    /// The real client's session against the emulator, line by line.
    fn run(
        emulator: &mut ShellEmulator,
        shell: &mut Shell,
        command: &str,
    ) -> (i32, String, Option<Effect>) {
        let (id, bytes) = shell.run(command);
        let mut effect = None;
        let mut answer = String::new();
        for line in String::from_utf8(bytes).unwrap().lines() {
            let (shown, e) = emulator.line(line);
            answer.push_str(&shown);
            effect = effect.or(e);
        }
        let (_, done) = shell.push(answer.as_bytes());
        let ran = done
            .into_iter()
            .find(|r| r.id == id)
            .expect("the command ended");
        (ran.status, ran.output, effect)
    }

    fn join(ssid: &str, persist: bool) -> WifiJoin {
        WifiJoin::new(
            ssid,
            "127.0.5.9".parse().unwrap(),
            "255.0.0.0".parse().unwrap(),
            persist,
        )
        .unwrap()
    }

    #[test]
    fn the_client_scans_joins_and_persists_through_the_emulated_shell() {
        let mut emulator = ShellEmulator::new(Network::defaults());
        let mut shell = Shell::new();
        shell.push(emulator.banner().as_bytes());
        let (status, scan, _) = run(&mut emulator, &mut shell, ardrone::proto::shell::SCAN);
        assert_eq!(status, 0);
        assert_eq!(join("mrocs-field", false).check_scan(&scan), Ok(()));
        assert!(join("home", false).check_scan(&scan).is_err());

        let kept = join("mrocs-field", true);
        let mut effects = Vec::new();
        let commands = std::iter::once(kept.join_command()).chain(kept.persist_commands());
        for command in commands {
            let (status, output, effect) = run(&mut emulator, &mut shell, &command);
            assert_eq!(status, 0, "{command}: {output}");
            effects.extend(effect);
        }
        assert_eq!(
            effects,
            vec![Effect::Join {
                ssid: "mrocs-field".into(),
                address: "127.0.5.9".parse().unwrap()
            }]
        );
        let script = emulator.file("/data/mrocs-wifi.sh").unwrap();
        assert!(
            script.starts_with("#!/bin/sh\n")
                && script.contains("ifconfig ath0 127.0.5.9 netmask 255.0.0.0 up"),
            "{script}"
        );
        assert!(
            emulator
                .file("/bin/wifi_setup.sh")
                .unwrap()
                .contains("/data/mrocs-wifi.sh &")
        );
        // A second join does not hook twice; forgetting unhooks.
        for command in kept.persist_commands() {
            run(&mut emulator, &mut shell, &command);
        }
        assert_eq!(
            emulator
                .file("/bin/wifi_setup.sh")
                .unwrap()
                .matches("mrocs-wifi")
                .count(),
            1
        );
        for command in forget_commands() {
            assert_eq!(run(&mut emulator, &mut shell, &command).0, 0, "{command}");
        }
        assert!(
            !emulator
                .file("/bin/wifi_setup.sh")
                .unwrap()
                .contains("mrocs-wifi")
        );
        assert!(emulator.file("/data/mrocs-wifi.sh").is_none());
    }

    #[test]
    fn unknown_commands_fail_as_busybox_says() {
        let mut emulator = ShellEmulator::new(Network::defaults());
        let mut shell = Shell::new();
        let (status, output, effect) = run(&mut emulator, &mut shell, "reboot now");
        assert_eq!((status, effect), (127, None));
        assert!(output.contains("reboot: not found"), "{output}");
        // A join naming an encrypted network does nothing.
        let (_, _, effect) = run(
            &mut emulator,
            &mut shell,
            "(sleep 1; iwconfig ath0 mode managed essid \"home\" ap any; ifconfig ath0 127.0.5.9 netmask 255.0.0.0 up) > /dev/null 2>&1 &",
        );
        assert_eq!(effect, None);
    }
}
