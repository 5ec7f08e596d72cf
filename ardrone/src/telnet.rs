//! The drone's telnet shell over TCP: the thin I/O around
//! [`proto::shell::Shell`](crate::proto::shell::Shell).

use std::net::SocketAddr;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::proto::shell::{Ran, Shell};

/// The drone's telnet port.
pub const PORT: u16 = 23;

#[derive(Debug, thiserror::Error)]
pub enum ShellError {
    #[error("no telnet shell at {addr}: {why} (is this an AR.Drone 2.0 on its own network?)")]
    Connect { addr: SocketAddr, why: String },
    #[error("the shell at {addr} did not finish `{command}` within {waited:?}")]
    Timeout {
        addr: SocketAddr,
        command: String,
        waited: Duration,
    },
    #[error("the shell at {addr} hung up during `{command}`")]
    HungUp { addr: SocketAddr, command: String },
    #[error("the shell at {addr}: {0}", addr = .1)]
    Io(std::io::Error, SocketAddr),
}

/// A root shell on a drone.
#[derive(Debug)]
pub struct DroneShell {
    addr: SocketAddr,
    stream: TcpStream,
    shell: Shell,
    /// How long one command may take.
    limit: Duration,
}

impl DroneShell {
    pub async fn connect(addr: SocketAddr, limit: Duration) -> Result<Self, ShellError> {
        let stream = match tokio::time::timeout(limit, TcpStream::connect(addr)).await {
            Ok(Ok(stream)) => stream,
            Ok(Err(e)) => {
                return Err(ShellError::Connect {
                    addr,
                    why: e.to_string(),
                });
            }
            Err(_) => {
                return Err(ShellError::Connect {
                    addr,
                    why: format!("no answer within {limit:?}"),
                });
            }
        };
        Ok(Self {
            addr,
            stream,
            shell: Shell::new(),
            limit,
        })
    }

    /// Runs `command` and waits for it to finish.
    pub async fn run(&mut self, command: &str) -> Result<Ran, ShellError> {
        let (id, bytes) = self.shell.run(command);
        let io = |e| ShellError::Io(e, self.addr);
        self.stream.write_all(&bytes).await.map_err(io)?;
        let deadline = tokio::time::Instant::now() + self.limit;
        let mut buf = [0u8; 4096];
        loop {
            let n = match tokio::time::timeout_at(deadline, self.stream.read(&mut buf)).await {
                Ok(Ok(0)) => {
                    return Err(ShellError::HungUp {
                        addr: self.addr,
                        command: command.to_owned(),
                    });
                }
                Ok(Ok(n)) => n,
                Ok(Err(e)) => return Err(ShellError::Io(e, self.addr)),
                Err(_) => {
                    return Err(ShellError::Timeout {
                        addr: self.addr,
                        command: command.to_owned(),
                        waited: self.limit,
                    });
                }
            };
            let (reply, done) = self.shell.push(&buf[..n]);
            if !reply.is_empty() {
                self.stream
                    .write_all(&reply)
                    .await
                    .map_err(|e| ShellError::Io(e, self.addr))?;
            }
            if let Some(ran) = done.into_iter().find(|r| r.id == id) {
                return Ok(ran);
            }
        }
    }
}
