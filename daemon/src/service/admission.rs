//! Who may hold a connection to the control API. Anyone on the machine can open
//! connections to a loopback port, so the API keeps a fixed number at once
//! (file descriptors stay free for recordings and drone links), and when all
//! are taken the connection that has waited longest without a request in
//! flight is closed to make room: a client that connects and asks at once is
//! always served, however many idle or half-open connections someone holds.
//!
//! Sans-IO: the API's accept loop asks, and closes what it is told to.

/// The open connections, oldest first, each with what the caller keeps for it
/// (what closes it).
#[derive(Debug)]
pub struct Admission<T> {
    cap: usize,
    next: u64,
    open: std::collections::VecDeque<Slot<T>>,
}

#[derive(Debug)]
struct Slot<T> {
    id: u64,
    busy: bool,
    handle: T,
}

/// The answer to a new connection.
#[derive(Debug, PartialEq, Eq)]
pub enum Admit<T> {
    /// Serve it, under this id; if a connection had to make room, close it.
    Accepted { id: u64, evicted: Option<T> },
    /// Every slot is serving a request: close the new connection.
    Refused(T),
}

impl<T> Admission<T> {
    pub fn new(cap: usize) -> Self {
        Self {
            cap: cap.max(1),
            next: 0,
            open: std::collections::VecDeque::new(),
        }
    }

    pub fn open(&self) -> usize {
        self.open.len()
    }

    /// A new connection, with what closes it.
    pub fn admit(&mut self, handle: T) -> Admit<T> {
        let mut evicted = None;
        if self.open.len() >= self.cap {
            match self.open.iter().position(|s| !s.busy) {
                Some(oldest_idle) => {
                    evicted = self.open.remove(oldest_idle).map(|s| s.handle);
                }
                None => return Admit::Refused(handle),
            }
        }
        let id = self.next;
        self.next += 1;
        self.open.push_back(Slot {
            id,
            busy: false,
            handle,
        });
        Admit::Accepted { id, evicted }
    }

    /// A request on this connection began (`true`) or was answered.
    pub fn busy(&mut self, id: u64, busy: bool) {
        if let Some(slot) = self.open.iter_mut().find(|s| s.id == id) {
            slot.busy = busy;
        }
    }

    /// The connection ended (or was evicted: then it is already gone).
    pub fn closed(&mut self, id: u64) {
        self.open.retain(|s| s.id != id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn accepted<T>(a: Admit<T>) -> (u64, Option<T>) {
        match a {
            Admit::Accepted { id, evicted } => (id, evicted),
            Admit::Refused(_) => panic!("refused"),
        }
    }

    #[test]
    fn a_full_table_makes_room_by_closing_the_oldest_idle_connection() {
        let mut table = Admission::new(3);
        let (a, _) = accepted(table.admit("a"));
        let (b, _) = accepted(table.admit("b"));
        let (_, none) = accepted(table.admit("c"));
        assert_eq!(none, None);
        // `a` is answering a request; `b` is the oldest one only holding a slot.
        table.busy(a, true);
        let (_, evicted) = accepted(table.admit("d"));
        assert_eq!(evicted, Some("b"));
        assert_eq!(table.open(), 3);
        // An evicted connection that then reports its end changes nothing.
        table.closed(b);
        assert_eq!(table.open(), 3);
        let (_, evicted) = accepted(table.admit("e"));
        assert_eq!(evicted, Some("c"));
        // Once answered, `a` is idle and the oldest again.
        table.busy(a, false);
        let (_, evicted) = accepted(table.admit("f"));
        assert_eq!(evicted, Some("a"));
    }

    #[test]
    fn when_every_slot_serves_a_request_new_connections_are_refused() {
        let mut table = Admission::new(2);
        for name in ["a", "b"] {
            let (id, _) = accepted(table.admit(name));
            table.busy(id, true);
        }
        assert_eq!(table.admit("c"), Admit::Refused("c"));
        assert_eq!(table.open(), 2);
        table.closed(0);
        let (id, evicted) = accepted(table.admit("d"));
        assert_eq!((id, evicted), (2, None));
    }

    #[test]
    fn a_flood_of_idle_connections_never_keeps_out_a_client_that_asks() {
        let mut table = Admission::new(64);
        for i in 0..20_000 {
            if let Admit::Accepted { .. } = table.admit(i) {}
        }
        assert_eq!(table.open(), 64);
        // The operator's `mrocs land`: in, and busy before the next flood wave.
        let (land, _) = accepted(table.admit(-1));
        table.busy(land, true);
        for i in 0..20_000 {
            let (_, evicted) = accepted(table.admit(i));
            assert_ne!(evicted, Some(-1));
        }
    }
}
