//! Property tests: encode → decode round trips for requests and replies, and the decoder fed
//! arbitrary bytes and arbitrarily split streams of valid replies mixed with garbage and torn
//! replies: it never panics, keeps memory bounded, accounts for every byte, and recovers every
//! intact reply.

use proptest::prelude::*;

use super::*;

fn digits<const N: usize>() -> impl Strategy<Value = Digits<N>> + Clone {
    (0..=Digits::<N>::MAX).prop_map(|v| Digits::new(v).expect("in range"))
}

fn step_range() -> impl Strategy<Value = StepRange> {
    (digits::<4>(), digits::<4>(), digits::<2>()).prop_map(|(start, end, cluster)| StepRange {
        start,
        end,
        cluster,
    })
}

fn continuous() -> impl Strategy<Value = Continuous> {
    (step_range(), digits::<1>(), digits::<2>()).prop_map(|(range, interval, scans)| Continuous {
        range,
        interval,
        scans,
    })
}

fn command() -> impl Strategy<Value = Command> {
    prop_oneof![
        Just(Command::Scip2),
        Just(Command::Vv),
        Just(Command::Pp),
        Just(Command::Ii),
        Just(Command::Bm),
        Just(Command::Qt),
        Just(Command::Rs),
        Just(Command::Rb),
        prop_oneof![
            Just(TimeMode::Enter),
            Just(TimeMode::Read),
            Just(TimeMode::Leave)
        ]
        .prop_map(Command::Tm),
        continuous().prop_map(Command::Md),
        continuous().prop_map(Command::Ms),
        continuous().prop_map(Command::Me),
        step_range().prop_map(Command::Gd),
        step_range().prop_map(Command::Gs),
        step_range().prop_map(Command::Ge),
        digits::<2>().prop_map(Command::Cr),
        digits::<6>().prop_map(Command::Ss),
        prop_oneof![Just(Sensitivity::Normal), Just(Sensitivity::High)].prop_map(Command::Hs),
    ]
}

fn tag() -> impl Strategy<Value = Option<Tag>> {
    proptest::option::of("[A-Za-z0-9 ._+@]{0,16}".prop_map(|t| Tag::new(&t).expect("valid")))
}

fn request() -> impl Strategy<Value = Request> {
    (command(), tag()).prop_map(|(command, tag)| Request { command, tag })
}

fn status() -> impl Strategy<Value = Status> {
    prop_oneof![
        Just(Status::OK),
        Just(Status::SCAN_DATA),
        "[0-9A-Z]{2}".prop_map(|s| {
            let b = s.as_bytes();
            Status::Code([b[0], b[1]])
        }),
    ]
}

/// A scan command over at most 300 steps, so replies stay small.
fn scan_command() -> impl Strategy<Value = Command> {
    let range = (0u32..9000, 0u32..300, 0u32..4).prop_map(|(start, len, cluster)| StepRange {
        start: Digits::new(start).expect("fits"),
        end: Digits::new(start + len).expect("fits"),
        cluster: Digits::new(cluster).expect("fits"),
    });
    let stream = (range.clone(), digits::<1>(), digits::<2>());
    prop_oneof![
        stream
            .clone()
            .prop_map(|(range, interval, scans)| Command::Md(Continuous {
                range,
                interval,
                scans
            })),
        stream
            .clone()
            .prop_map(|(range, interval, scans)| Command::Ms(Continuous {
                range,
                interval,
                scans
            })),
        stream.prop_map(|(range, interval, scans)| Command::Me(Continuous {
            range,
            interval,
            scans
        })),
        range.clone().prop_map(Command::Gd),
        range.clone().prop_map(Command::Gs),
        range.prop_map(Command::Ge),
    ]
}

/// A scan that fits `command`'s format and step count.
fn scan_for(command: Command) -> impl Strategy<Value = Scan> {
    let format = command.code().scan_format().expect("scan command");
    let count = command.step_range().map_or(0, StepRange::value_count);
    let max = format.width.max();
    let values = proptest::collection::vec(0..=max, count);
    let intensities = proptest::collection::vec(0..=max, count)
        .prop_map(move |values| format.intensity.then_some(values));
    (0..=Width::Four.max(), values, intensities).prop_map(|(timestamp_ms, ranges, intensities)| {
        Scan {
            timestamp_ms,
            ranges,
            intensities,
        }
    })
}

fn info_lines() -> impl Strategy<Value = Vec<InfoLine>> {
    proptest::collection::vec(
        ("[A-Z]{4}", "[ -~]{0,60}").prop_map(|(k, v)| InfoLine::new(k, v)),
        1..8,
    )
}

/// The echo of `command` with an arbitrary tag.
fn echo_of(command: Command) -> impl Strategy<Value = Vec<u8>> {
    tag().prop_map(move |tag| Request { command, tag }.echo())
}

/// A consistent (echo, status, body) triple, as the emulator would produce.
fn reply_parts() -> impl Strategy<Value = (Vec<u8>, Status, Body)> {
    prop_oneof![
        (request(), status()).prop_map(|(r, s)| (r.echo(), s, Body::Empty)),
        (
            prop_oneof![Just(Command::Vv), Just(Command::Pp), Just(Command::Ii)]
                .prop_flat_map(echo_of),
            info_lines()
        )
            .prop_map(|(echo, lines)| (echo, Status::OK, Body::Info(lines))),
        (echo_of(Command::Tm(TimeMode::Read)), 0..=Width::Four.max()).prop_map(|(echo, ms)| (
            echo,
            Status::OK,
            Body::Time(ms)
        )),
        scan_command()
            .prop_flat_map(|command| (echo_of(command), scan_for(command)))
            .prop_map(|(echo, scan)| (echo, Status::SCAN_DATA, Body::Scan(scan))),
    ]
}

fn encoded_reply() -> impl Strategy<Value = Vec<u8>> {
    reply_parts().prop_map(|(echo, status, body)| {
        encode_reply(&echo, status, &body).expect("consistent parts encode")
    })
}

/// One piece of a test stream.
#[derive(Clone, Debug)]
enum Piece {
    /// A valid reply that must come out of the decoder.
    Intact(Vec<u8>),
    /// Arbitrary bytes, then LF (so the next reply starts on a line of its own).
    Garbage(Vec<u8>),
    /// Bytes that cannot be part of an echo line, without LF.
    HighGarbage(Vec<u8>),
    /// A valid reply cut off after one of its line breaks, before its blank line.
    Torn(Vec<u8>),
}

fn piece() -> impl Strategy<Value = Piece> {
    prop_oneof![
        3 => encoded_reply().prop_map(Piece::Intact),
        1 => proptest::collection::vec(any::<u8>(), 0..80).prop_map(|mut g| {
            g.push(b'\n');
            Piece::Garbage(g)
        }),
        1 => proptest::collection::vec(0x80u8..=0xFF, 1..20).prop_map(Piece::HighGarbage),
        1 => (encoded_reply(), any::<prop::sample::Index>()).prop_map(|(reply, at)| {
            let breaks: Vec<usize> = reply
                .iter()
                .enumerate()
                .filter(|&(i, &b)| b == b'\n' && i + 2 < reply.len())
                .map(|(i, _)| i + 1)
                .collect();
            let cut = if breaks.is_empty() { 0 } else { breaks[at.index(breaks.len())] };
            Piece::Torn(reply[..cut].to_vec())
        }),
    ]
}

impl Piece {
    fn bytes(&self) -> &[u8] {
        match self {
            Piece::Intact(b) | Piece::Garbage(b) | Piece::HighGarbage(b) | Piece::Torn(b) => b,
        }
    }
}

/// Pushes `stream` in pieces cut at `cuts`, draining after each push; checks the memory bound
/// and that every byte comes out exactly once (as a reply or as dropped bytes).
fn decode_in_pieces(stream: &[u8], cuts: &[usize], max_reply_len: usize) -> Vec<Reply> {
    let mut decoder = Decoder::with_max_reply_len(max_reply_len);
    let mut out = Vec::new();
    let mut accounted = Vec::new();
    let mut cuts: Vec<usize> = cuts.iter().map(|&c| c % (stream.len() + 1)).collect();
    cuts.push(stream.len());
    cuts.sort_unstable();
    let mut from = 0;
    for cut in cuts {
        decoder.push(&stream[from..cut]);
        from = cut;
        for event in decoder.events() {
            match event {
                Event::Reply(reply) => {
                    accounted.extend_from_slice(&reply.raw);
                    out.push(reply);
                }
                Event::Error(error) => accounted.extend_from_slice(&error.raw),
            }
        }
        assert!(decoder.buffered() <= max_reply_len.max(4 * MAX_LINE_LEN));
    }
    while let Some(event) = decoder.finish() {
        match event {
            Event::Reply(reply) => {
                accounted.extend_from_slice(&reply.raw);
                out.push(reply);
            }
            Event::Error(error) => accounted.extend_from_slice(&error.raw),
        }
    }
    assert_eq!(
        accounted, stream,
        "every byte is a reply or reported as dropped"
    );
    out
}

proptest! {
    #[test]
    fn requests_round_trip(request in request(), terminator in prop_oneof![
        Just(&b"\n"[..]), Just(&b"\r"[..]), Just(&b"\r\n"[..]), Just(&b""[..])
    ]) {
        let mut line = request.echo();
        prop_assert_eq!(request.encode(), [line.as_slice(), b"\n"].concat());
        line.extend_from_slice(terminator);
        prop_assert_eq!(Request::parse(&line), Ok(request));
    }

    #[test]
    fn request_parser_never_panics(line in proptest::collection::vec(any::<u8>(), 0..40)) {
        if let Ok(request) = Request::parse(&line) {
            prop_assert_eq!(Request::parse(&request.echo()), Ok(request));
        }
    }

    #[test]
    fn replies_round_trip((echo, status, body) in reply_parts()) {
        let bytes = encode_reply(&echo, status, &body).expect("consistent parts encode");
        let reply = Reply::parse(&bytes).expect("what the encoder builds decodes");
        prop_assert_eq!(&reply.echo.line, &echo);
        prop_assert_eq!(reply.status, status);
        prop_assert_eq!(&reply.body, &body);
        prop_assert_eq!(&reply.raw, &bytes);
    }

    #[test]
    fn arbitrary_bytes_never_panic_and_stay_bounded(
        stream in proptest::collection::vec(any::<u8>(), 0..4000),
        cuts in proptest::collection::vec(any::<usize>(), 0..20),
    ) {
        decode_in_pieces(&stream, &cuts, 1024);
    }

    #[test]
    fn intact_replies_survive_garbage_tears_and_splits(
        pieces in proptest::collection::vec(piece(), 1..12),
        cuts in proptest::collection::vec(any::<usize>(), 0..30),
    ) {
        let stream: Vec<u8> = pieces.iter().flat_map(|p| p.bytes().to_vec()).collect();
        let decoded = decode_in_pieces(&stream, &cuts, DEFAULT_MAX_REPLY_LEN);
        let mut decoded = decoded.iter().map(|r| r.raw.as_slice());
        for piece in &pieces {
            if let Piece::Intact(expected) = piece {
                prop_assert!(
                    decoded.any(|raw| raw == expected.as_slice()),
                    "lost reply {:?}", String::from_utf8_lossy(expected)
                );
            }
        }
    }
}

#[test]
fn md_stream_exact_bytes() {
    // MD, steps 0–2, no grouping, every scan, two scans, tagged.
    let range = StepRange {
        start: Digits::new(0).expect("fits"),
        end: Digits::new(2).expect("fits"),
        cluster: Digits::new(1).expect("fits"),
    };
    let md = Command::Md(Continuous {
        range,
        interval: Digits::new(0).expect("fits"),
        scans: Digits::new(2).expect("fits"),
    });
    let tag = Tag::new("s1").expect("valid");
    assert_eq!(md.encode(Some(&tag)), b"MD0000000201002;s1\n");

    let request = Request {
        command: md,
        tag: Some(tag),
    };
    let scan = |timestamp_ms, ranges: [u32; 3]| {
        Body::Scan(Scan {
            timestamp_ms,
            ranges: ranges.to_vec(),
            intensities: None,
        })
    };
    let remaining = |n| {
        Request {
            command: md.with_scans(Digits::new(n).expect("fits")),
            ..request.clone()
        }
        .echo()
    };
    let stream = [
        encode_reply(&request.echo(), Status::OK, &Body::Empty),
        encode_reply(
            &remaining(1),
            Status::SCAN_DATA,
            &scan(1000, [392, 392, 391]),
        ),
        encode_reply(&remaining(0), Status::SCAN_DATA, &scan(1025, [20, 5600, 1])),
    ]
    .into_iter()
    .collect::<Result<Vec<_>, _>>()
    .expect("encodes")
    .concat();

    // Sums and encodings worked out by hand from the specification's rules.
    let expected: &[u8] = b"MD0000000201002;s1\n00P\n\n\
MD0000000201001;s1\n99b\n00?Xg\n068068067I\n\n\
MD0000000201000;s1\n99b\n00@1A\n00D1GP001m\n\n";
    assert_eq!(
        String::from_utf8_lossy(&stream),
        String::from_utf8_lossy(expected)
    );

    let mut decoder = Decoder::new();
    decoder.push(&stream);
    let replies: Vec<Reply> = decoder
        .events()
        .map(|event| match event {
            Event::Reply(reply) => reply,
            Event::Error(error) => panic!("{error}"),
        })
        .collect();
    let summary: Vec<_> = replies
        .iter()
        .map(|r| {
            (
                r.outcome(),
                r.remaining_scans(),
                r.scan().map(|s| (s.timestamp_ms, s.ranges.clone())),
                r.echo.request.as_ref().and_then(|q| q.tag.clone()),
            )
        })
        .collect();
    let s1 = Some(Tag::new("s1").expect("valid"));
    assert_eq!(
        summary,
        vec![
            (Ok(Success::Ok), Some(2), None, s1.clone()),
            (
                Ok(Success::ScanData),
                Some(1),
                Some((1000, vec![392, 392, 391])),
                s1.clone()
            ),
            (
                Ok(Success::ScanData),
                Some(0),
                Some((1025, vec![20, 5600, 1])),
                s1
            ),
        ]
    );
    let second = replies.get(2).and_then(Reply::scan).expect("scan");
    assert_eq!(
        second.classified(20).collect::<Vec<_>>(),
        vec![Range::Distance(20), Range::Distance(5600), Range::Error(1)]
    );
}
