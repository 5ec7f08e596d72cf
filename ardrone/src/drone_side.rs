//! The drone's side of its TCP ports, for the programs that play a drone (the
//! simulator and the test drone): what the firmware does with connections, kept
//! in one place so both behave alike.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use tokio::io::AsyncWriteExt;
use tokio::net::TcpListener;

/// Serves the control port (TCP 5559): every configuration dump the firmware
/// has ready (`take_dump`) is written to the newest connection. Only the newest
/// is served, as the drone serves one client: an older one, whose client may be
/// gone, must not swallow a dump, and neither may a client that has hung up.
pub async fn serve_control<F>(listener: TcpListener, take_dump: F)
where
    F: Fn() -> Option<Vec<u8>> + Clone + Send + 'static,
{
    let newest = Arc::new(AtomicU32::new(0));
    while let Ok((mut stream, _)) = listener.accept().await {
        let generation = newest.fetch_add(1, Ordering::SeqCst) + 1;
        let (take_dump, newest) = (take_dump.clone(), newest.clone());
        tokio::spawn(async move {
            let mut probe = [0u8; 64];
            while newest.load(Ordering::SeqCst) == generation {
                if matches!(stream.try_read(&mut probe), Ok(0)) {
                    return;
                }
                match take_dump() {
                    Some(bytes) => {
                        if stream.write_all(&bytes).await.is_err() {
                            return;
                        }
                    }
                    // The firmware has no push of its own to wait on.
                    None => tokio::time::sleep(Duration::from_millis(10)).await,
                }
            }
        });
    }
}
