//! The subprotocol name `foxglove.websocket.v1`, which interface.md promises, in front of the
//! `foxglove` crate's server, which negotiates only `foxglove.sdk.v1` and `foxglove.sdk.v1.1`
//! (the same protocol v1: Foxglove renamed it in 2025, and the crate never accepted the old
//! name).
//!
//! The `--live` address is served by this small TCP front. For each connection it reads the
//! HTTP upgrade request's head; when the client offers only the old name, the front offers the
//! new one in its place and, in the server's `101` answer, names the old one back. Then it only
//! copies bytes both ways: the WebSocket and Foxglove protocols stay the crate's, untouched. A
//! client that offers `foxglove.sdk.v1` (the current Foxglove app) gets the server's answer
//! unchanged.
//!
//! The front never slows a task: it runs on its own threads, and a client that stops reading
//! stops the copy towards it, so the crate's server sees a slow client and drops its oldest
//! messages as it would without the front.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The name interface.md fixes, and the name the crate speaks.
pub const OLD_NAME: &str = "foxglove.websocket.v1";
pub const NEW_NAME: &str = "foxglove.sdk.v1";

/// The largest request or response head accepted.
const MAX_HEAD: usize = 16 * 1024;

/// Serves `listener`, forwarding every connection to `backend`, until `stop` is set.
pub fn serve(listener: TcpListener, backend: SocketAddr, stop: Arc<AtomicBool>) -> std::io::Result<()> {
    listener.set_nonblocking(true)?;
    std::thread::Builder::new().name("rexy-live-front".into()).spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            match listener.accept() {
                Ok((client, _)) => {
                    let _ = std::thread::Builder::new()
                        .name("rexy-live-conn".into())
                        .spawn(move || connection(client, backend));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    })?;
    Ok(())
}

/// Reads until the end of an HTTP head (`\r\n\r\n`): the head, and whatever followed it.
fn read_head(s: &mut TcpStream) -> std::io::Result<(Vec<u8>, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(i + 4);
            return Ok((buf, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(std::io::Error::other("HTTP head too long"));
        }
        let n = s.read(&mut chunk)?;
        if n == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The head with the `Sec-WebSocket-Protocol` header's value changed by `f` (other lines as
/// they were).
fn edit_protocol(head: &[u8], f: impl Fn(&str) -> String) -> Vec<u8> {
    let text = String::from_utf8_lossy(head);
    let mut out = String::with_capacity(text.len() + 8);
    for line in text.split_inclusive("\r\n") {
        match line.split_once(':') {
            Some((name, value)) if name.trim().eq_ignore_ascii_case("sec-websocket-protocol") => {
                out.push_str(name);
                out.push_str(": ");
                out.push_str(&f(value.trim()));
                out.push_str("\r\n");
            }
            _ => out.push_str(line),
        }
    }
    out.into_bytes()
}

/// The subprotocols a request head offers.
fn offered(head: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(head)
        .split("\r\n")
        .filter_map(|l| l.split_once(':'))
        .filter(|(n, _)| n.trim().eq_ignore_ascii_case("sec-websocket-protocol"))
        .flat_map(|(_, v)| v.split(',').map(|p| p.trim().to_string()).collect::<Vec<_>>())
        .collect()
}

fn connection(mut client: TcpStream, backend: SocketAddr) {
    let _ = client.set_nodelay(true);
    let Ok((head, rest)) = read_head(&mut client) else { return };
    let protos = offered(&head);
    let aliased = protos.iter().any(|p| p == OLD_NAME) && !protos.iter().any(|p| p.starts_with("foxglove.sdk."));
    let head = if aliased {
        edit_protocol(&head, |v| {
            v.split(',').map(|p| if p.trim() == OLD_NAME { NEW_NAME } else { p.trim() }).collect::<Vec<_>>().join(", ")
        })
    } else {
        head
    };
    let Ok(mut server) = TcpStream::connect(backend) else { return };
    let _ = server.set_nodelay(true);
    if server.write_all(&head).and_then(|()| server.write_all(&rest)).is_err() {
        return;
    }
    let Ok((answer, after)) = read_head(&mut server) else { return };
    let answer = if aliased {
        edit_protocol(&answer, |v| if v == NEW_NAME { OLD_NAME.into() } else { v.into() })
    } else {
        answer
    };
    if client.write_all(&answer).and_then(|()| client.write_all(&after)).is_err() {
        return;
    }
    // From here on, bytes both ways.
    let (Ok(mut c2), Ok(mut s2)) = (client.try_clone(), server.try_clone()) else { return };
    let up = std::thread::Builder::new().name("rexy-live-up".into()).spawn(move || {
        let _ = std::io::copy(&mut c2, &mut s2);
        let _ = s2.shutdown(Shutdown::Write);
    });
    let _ = std::io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    if let Ok(up) = up {
        let _ = up.join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_protocol_header_is_rewritten_and_nothing_else() {
        let head =
            b"GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\nUpgrade: websocket\r\n\r\n";
        assert_eq!(offered(head), [OLD_NAME]);
        let out = edit_protocol(head, |_| NEW_NAME.into());
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\nUpgrade: websocket\r\n\r\n"
        );
    }
}
