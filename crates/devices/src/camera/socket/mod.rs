//! The virtual rig's camera socket: frames over a Unix stream socket, with the framing of
//! [`wire`] (drawn there). [`FrameServer`] is the camera end (the simulator's emulator serves
//! with it); [`SocketCamera`] is the recorder's end, a [`super::CameraSource`] like any
//! real camera, so the recorder is the same program in the field and on the virtual rig.

mod client;
mod server;
pub mod wire;

pub use client::{SocketCamera, SocketCameraConfig};
pub use server::{Delivery, FrameServer, ServerError};
pub use wire::WireError;

#[cfg(test)]
mod tests {
    use std::io::Write;
    use std::os::unix::net::UnixListener;
    use std::path::Path;
    use std::thread;
    use std::time::Duration;

    use super::wire::{FrameHeader, HEADER_LEN};
    use super::*;
    use crate::camera::{CameraError, CameraSource, Frame, PixelEncoding};

    const WAIT: Duration = Duration::from_secs(5);

    fn frame(sequence: u64) -> Frame {
        let (width, height, step) = (5u32, 3u32, 16u32);
        Frame {
            width,
            height,
            encoding: PixelEncoding::Rgb8,
            step,
            data: (0..step * height)
                .map(|i| (i as u64 + sequence) as u8)
                .collect(),
            capture_stamp_ns: 1_000_000 * sequence as i64,
            device_stamp_ns: None,
            sequence,
        }
    }

    fn connect(path: &Path, camera_minus_host_ns: i64) -> SocketCamera {
        SocketCamera::connect(SocketCameraConfig {
            path: path.to_owned(),
            camera_minus_host_ns,
        })
        .unwrap()
    }

    /// Sends until a client takes the frame.
    fn send_when_connected(server: &mut FrameServer, frame: &Frame) {
        for _ in 0..1000 {
            if server.send(frame).unwrap() == Delivery::Sent {
                return;
            }
            thread::sleep(Duration::from_millis(5));
        }
        panic!("no client took frame {}", frame.sequence);
    }

    #[test]
    fn frames_round_trip_through_a_real_socket() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let mut server = FrameServer::bind(&path).unwrap();
        let sender = thread::spawn(move || {
            for sequence in 0..5 {
                send_when_connected(&mut server, &frame(sequence));
            }
            server
        });
        let mut camera = connect(&path, 250);
        for sequence in 0..5 {
            let got = camera.next_frame(WAIT).unwrap().expect("a frame");
            let sent = frame(sequence);
            assert_eq!(got.data, sent.data);
            assert_eq!((got.width, got.height, got.step), (5, 3, 16));
            assert_eq!(got.encoding, PixelEncoding::Rgb8);
            assert_eq!(got.sequence, sequence);
            assert_eq!(got.device_stamp_ns, Some(sent.capture_stamp_ns));
            assert_eq!(got.capture_stamp_ns, sent.capture_stamp_ns - 250);
        }
        let server = sender.join().unwrap();
        drop(server);
        assert!(!path.exists(), "the socket file is removed on drop");
        let err = camera.next_frame(WAIT).unwrap_err();
        assert!(matches!(err, CameraError::Disconnected { .. }), "{err}");
    }

    #[test]
    fn no_server_is_disconnected() {
        let dir = tempfile::tempdir().unwrap();
        let err = SocketCamera::connect(SocketCameraConfig {
            path: dir.path().join("absent.sock"),
            camera_minus_host_ns: 0,
        })
        .unwrap_err();
        assert!(matches!(err, CameraError::Disconnected { .. }), "{err}");
        assert!(err.to_string().contains("absent.sock"), "{err}");
    }

    #[test]
    fn server_drops_a_leaving_client_and_serves_the_next() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let mut server = FrameServer::bind(&path).unwrap();
        assert_eq!(server.send(&frame(0)).unwrap(), Delivery::NoClient);

        let mut first = connect(&path, 0);
        assert_eq!(server.send(&frame(1)).unwrap(), Delivery::Sent);
        assert_eq!(first.next_frame(WAIT).unwrap().unwrap().sequence, 1);
        drop(first);
        let deliveries: Vec<_> = (2..6).map(|s| server.send(&frame(s)).unwrap()).collect();
        assert_eq!(deliveries[0], Delivery::ClientLeft, "{deliveries:?}");

        let mut second = connect(&path, 0);
        assert_eq!(server.send(&frame(9)).unwrap(), Delivery::Sent);
        assert_eq!(second.next_frame(WAIT).unwrap().unwrap().sequence, 9);
    }

    #[test]
    fn a_partial_frame_survives_a_timeout() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let listener = UnixListener::bind(&path).unwrap();
        let mut camera = connect(&path, 0);
        let (mut peer, _) = listener.accept().unwrap();
        let sent = frame(3);
        let mut bytes = FrameHeader::for_frame(&sent).unwrap().encode().to_vec();
        bytes.extend(&sent.data);

        assert_eq!(camera.next_frame(Duration::from_millis(20)).unwrap(), None);
        peer.write_all(&bytes[..HEADER_LEN + 7]).unwrap();
        assert_eq!(camera.next_frame(Duration::from_millis(20)).unwrap(), None);
        peer.write_all(&bytes[HEADER_LEN + 7..]).unwrap();
        assert_eq!(camera.next_frame(WAIT).unwrap().unwrap().data, sent.data);
    }

    #[test]
    fn closing_mid_frame_is_disconnected_and_says_so() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let listener = UnixListener::bind(&path).unwrap();
        let mut camera = connect(&path, 0);
        let (mut peer, _) = listener.accept().unwrap();
        let header = FrameHeader::for_frame(&frame(0)).unwrap().encode();
        peer.write_all(&header).unwrap();
        peer.write_all(&[1, 2, 3]).unwrap();
        drop(peer);
        let err = camera.next_frame(WAIT).unwrap_err();
        assert!(matches!(err, CameraError::Disconnected { .. }), "{err}");
        assert!(err.to_string().contains("middle of a frame"), "{err}");
    }

    /// Writes `bytes` from a raw peer; returns the camera's error.
    fn error_for(bytes: &[u8]) -> (CameraError, SocketCamera) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let listener = UnixListener::bind(&path).unwrap();
        let mut camera = connect(&path, 0);
        let (mut peer, _) = listener.accept().unwrap();
        peer.write_all(bytes).unwrap();
        let err = camera.next_frame(WAIT).unwrap_err();
        (err, camera)
    }

    #[test]
    fn garbage_is_a_clear_error_then_disconnected() {
        let (err, mut camera) = error_for(&[b'x'; 100]);
        assert!(matches!(err, CameraError::Wire { .. }), "{err}");
        assert!(err.to_string().contains("not \"SRCF\""), "{err}");
        assert!(err.to_string().contains("after 44 B"), "{err}");
        let err = camera.next_frame(WAIT).unwrap_err();
        assert!(matches!(err, CameraError::Disconnected { .. }), "{err}");
    }

    #[test]
    fn an_absurd_size_is_refused_before_allocating() {
        let mut header = FrameHeader::for_frame(&frame(0)).unwrap().encode();
        header[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let (err, _) = error_for(&header);
        assert!(err.to_string().contains("`height` is 4294967295"), "{err}");
    }

    #[test]
    fn bind_replaces_stale_sockets_only() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        drop(UnixListener::bind(&path).unwrap());
        assert!(path.exists(), "a dead listener leaves its file");
        let live = FrameServer::bind(&path).unwrap();
        let err = FrameServer::bind(&path).unwrap_err();
        assert!(matches!(err, ServerError::InUse { .. }), "{err}");
        drop(live);

        let file = dir.path().join("notes.txt");
        std::fs::write(&file, "keep me").unwrap();
        let err = FrameServer::bind(&file).unwrap_err();
        assert!(matches!(err, ServerError::NotASocket { .. }), "{err}");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
    }

    #[test]
    fn inconsistent_frames_are_refused_by_the_server() {
        let dir = tempfile::tempdir().unwrap();
        let mut server = FrameServer::bind(dir.path().join("camera.sock")).unwrap();
        let mut bad = frame(4);
        bad.data.pop();
        let err = server.send(&bad).unwrap_err();
        assert!(err.to_string().contains("frame 4"), "{err}");
    }
}
