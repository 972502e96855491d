//! Tick frames: one drone's messages of one tick under one header (protocol version 5, issue 16).
//!
//! A flying drone sends a state every tick, a searched delta at every move and a claim, release or
//! reached notice whenever its target changes: about 3.7 messages a tick, each with its own 21-byte
//! header and each handled on its own by every receiver (~520 messages per drone per tick at 128
//! drones, where that handling was most of a drone's CPU). A frame carries them under one header, as
//! one zenoh sample, in the order the drone decided them. Receivers unpack it into the envelopes it
//! stands for and handle each exactly as if it had come alone: framing changes what crosses the
//! network, not what any drone does with it, so the simulator (which moves envelopes) needs no frames.
//!
//! Only the per-tick kinds travel in a frame ([`framable`]); digests, summaries, snapshots and map
//! updates keep their own keys and subscribers. Under tiles a frame goes out under the sender's tile,
//! so there it carries only what goes under a tile, and the searched delta (and a done drone's state)
//! goes out alone, globally ([`pack`]).

use serde::{Deserialize, Serialize};

use crate::{Body, DecodeError, Envelope, Header, decode_payload, encode_payload, topics};

/// The key segment frames travel under (`swarm/v6/<mission>/tick/<id>`, or `.../tick/<tx>/<ty>/<id>`
/// under tiles): a spatial kind ([`crate::topics::SPATIAL_KINDS`]).
pub const FRAME_KIND: &str = "tick";

/// Whether a message of this body may travel in a frame: the kinds a drone sends every tick.
pub fn framable(body: &Body) -> bool {
    matches!(
        body,
        Body::State(_) | Body::Searched(_) | Body::Claim(_) | Body::Release(_) | Body::Reached(_)
    )
}

/// One drone's messages of one tick: a header, then the bodies in the order they were decided.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickFrame {
    /// Version, mission, sender: every body's.
    pub header: Header,
    /// The messages, each of a [`framable`] kind.
    pub bodies: Vec<Body>,
}

impl TickFrame {
    /// Encodes to postcard bytes: the header, then the bodies as a postcard `Vec`.
    pub fn encode(&self) -> Vec<u8> {
        encode_payload(self)
    }

    /// Decodes and checks version and mission, as [`Envelope::decode`] does, and that every body is
    /// of a framable kind (a frame is no way around a kind's own key and subscribers).
    pub fn decode(bytes: &[u8], mission: u64) -> Result<TickFrame, DecodeError> {
        let frame: TickFrame = decode_payload(bytes, mission, "frame")?;
        if let Some(b) = frame.bodies.iter().find(|b| !framable(b)) {
            return Err(DecodeError::NotFramable(b.kind()));
        }
        Ok(frame)
    }

    /// The envelopes the frame stands for, in order.
    pub fn envelopes(self) -> impl Iterator<Item = Envelope> {
        let header = self.header;
        self.bodies
            .into_iter()
            .map(move |body| Envelope { header, body })
    }
}

/// The messages a payload that arrived under `key` carries, if they are its sender's to publish there: a
/// tick frame under the sender's `tick` key, or one message under its kind's key (empty otherwise; a key
/// zenoh relabelled on the way counts as not the sender's here). For listeners that only read, such
/// as the operator's tool; a drone checks and counts more (`DroneCore::decode_packet_from`).
pub fn messages_under(key: &str, bytes: &[u8], mission: u64) -> Vec<Envelope> {
    let own = |kind: &str, sender| topics::is_key_of(mission, kind, sender, key);
    if topics::is_frame_key(mission, key) {
        return match TickFrame::decode(bytes, mission) {
            Ok(f) if own(FRAME_KIND, f.header.sender) => f.envelopes().collect(),
            _ => Vec::new(),
        };
    }
    match Envelope::decode(bytes, mission) {
        Ok(e) if own(e.body.kind(), e.header.sender) => vec![e],
        _ => Vec::new(),
    }
}

/// One payload a drone publishes: a message alone, or a frame of several.
#[derive(Clone, Debug, PartialEq)]
pub enum Packet {
    /// A message under its own kind's key.
    One(Envelope),
    /// Messages of one tick under [`FRAME_KIND`].
    Frame(TickFrame),
}

impl Packet {
    /// The key segment it travels under.
    pub fn kind(&self) -> &'static str {
        match self {
            Packet::One(e) => e.body.kind(),
            Packet::Frame(_) => FRAME_KIND,
        }
    }

    /// Whether it goes out under its sender's tile when the mission has tiles (a frame always does:
    /// under tiles it holds only spatial kinds; see [`topics::goes_under_tile`] for one message).
    pub fn goes_under_tile(&self) -> bool {
        match self {
            Packet::One(e) => topics::goes_under_tile(&e.body),
            Packet::Frame(_) => true,
        }
    }

    /// The messages it carries, in order.
    pub fn into_envelopes(self) -> Vec<Envelope> {
        match self {
            Packet::One(e) => vec![e],
            Packet::Frame(f) => f.envelopes().collect(),
        }
    }

    /// Its payload bytes.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            Packet::One(e) => e.encode(),
            Packet::Frame(f) => f.encode(),
        }
    }
}

/// Packs one tick's messages, all of one sender: the framable ones go in one frame, which takes the
/// place of the first of them, and the others keep their order around it. `tiled`: the frame goes
/// out under the sender's tile, so what must reach every drone (a searched delta, a done drone's
/// state: [`topics::goes_under_tile`]) stays out of it and goes alone. A frame that would hold one
/// message is sent as that message.
pub fn pack(out: Vec<Envelope>, tiled: bool) -> Vec<Packet> {
    let in_frame = |e: &Envelope| framable(&e.body) && (!tiled || topics::goes_under_tile(&e.body));
    let framed = out.iter().filter(|e| in_frame(e)).count();
    if framed < 2 {
        return out.into_iter().map(Packet::One).collect();
    }
    let mut packets = Vec::with_capacity(out.len() - framed + 1);
    let mut frame: Option<usize> = None;
    for e in out {
        if !in_frame(&e) {
            packets.push(Packet::One(e));
            continue;
        }
        match frame {
            Some(at) => {
                if let Packet::Frame(f) = &mut packets[at] {
                    f.bodies.push(e.body);
                }
            }
            None => {
                frame = Some(packets.len());
                packets.push(Packet::Frame(TickFrame {
                    header: e.header,
                    bodies: vec![e.body],
                }));
            }
        }
    }
    packets
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::header;
    use crate::{ClaimMsg, Digest, Mode, Searched, State, Visit};

    fn env(body: Body) -> Envelope {
        Envelope {
            header: header(),
            body,
        }
    }

    fn tick() -> Vec<Envelope> {
        let claim = ClaimMsg { round: 4, cell: 9 };
        vec![
            env(Body::Release(ClaimMsg { round: 4, cell: 2 })),
            env(Body::Claim(claim)),
            env(Body::Searched(Searched {
                seq: 5,
                round: 4,
                visits: vec![Visit { cell: 8, count: 1 }],
            })),
            env(Body::State(State {
                round: 5,
                x: 1,
                y: 2,
                battery: None,
                mode: Mode::Searching,
                target: Some(9),
                update: 0,
            })),
            env(Body::Digest(Digest {
                round: 5,
                searched: 1,
                bits: vec![1, 0],
            })),
        ]
    }

    /// Every envelope the packets carry, in the order a receiver handles them.
    fn unpacked(packets: &[Packet]) -> Vec<Envelope> {
        let mut out = Vec::new();
        for p in packets {
            match p {
                Packet::One(e) => out.push(Envelope::decode(&e.encode(), 42).expect("one")),
                Packet::Frame(f) => out.extend(
                    TickFrame::decode(&f.encode(), 42)
                        .expect("frame")
                        .envelopes(),
                ),
            }
        }
        out
    }

    #[test]
    fn a_flat_tick_is_one_frame_and_its_digest() {
        let packets = pack(tick(), false);
        let kinds: Vec<_> = packets.iter().map(Packet::kind).collect();
        assert_eq!(kinds, ["tick", "digest"]);
        assert_eq!(unpacked(&packets), tick(), "nothing lost or reordered");
        // One header instead of four, and a one-byte count.
        let alone: usize = tick()[..4].iter().map(|e| e.encode().len()).sum();
        let header = postcard::to_stdvec(&header()).expect("header").len();
        assert_eq!(packets[0].encode().len(), alone - 3 * header + 1);
    }

    #[test]
    fn under_tiles_the_searched_delta_goes_alone() {
        let packets = pack(tick(), true);
        let kinds: Vec<_> = packets.iter().map(Packet::kind).collect();
        assert_eq!(kinds, ["tick", "searched", "digest"]);
        let got = unpacked(&packets);
        let mut want = tick();
        // The frame (release, claim, state) stands where the release stood.
        want.swap(2, 3);
        assert_eq!(got, want);
    }

    #[test]
    fn a_reader_takes_messages_only_under_their_senders_keys() {
        let packets = pack(tick(), false);
        let (frame, digest) = (packets[0].encode(), packets[1].encode());
        let key = |kind, id| topics::of(42, kind, id);
        assert_eq!(messages_under(&key("tick", 3), &frame, 42), tick()[..4]);
        assert_eq!(
            messages_under(&topics::tiled(42, "tick", (1, 1), 3), &frame, 42).len(),
            4
        );
        assert_eq!(messages_under(&key("digest", 3), &digest, 42), tick()[4..]);
        for (k, bytes) in [
            (key("tick", 4), &frame),
            (key("state", 3), &frame),
            (key("tick", 3), &digest),
            (key("state", 3), &digest),
        ] {
            assert!(messages_under(&k, bytes, 42).is_empty(), "{k}");
        }
        assert!(messages_under(&key("tick", 3), &frame, 43).is_empty());
    }

    #[test]
    fn under_tiles_a_done_drones_state_goes_alone_and_flat() {
        let mut done = tick();
        if let Body::State(s) = &mut done[3].body {
            s.mode = Mode::Done;
        }
        let packets = pack(done.clone(), true);
        let kinds: Vec<_> = packets.iter().map(Packet::kind).collect();
        assert_eq!(kinds, ["tick", "searched", "state", "digest"]);
        let under: Vec<_> = packets.iter().map(Packet::goes_under_tile).collect();
        assert_eq!(under, [true, false, false, false]);
        // Flat, it rides in the frame as any state does.
        assert_eq!(unpacked(&pack(done.clone(), false)), done);
    }

    #[test]
    fn a_frame_of_one_is_that_message() {
        let state = tick().swap_remove(3);
        assert_eq!(pack(vec![state.clone()], false), [Packet::One(state)]);
        assert!(pack(Vec::new(), false).is_empty());
    }

    #[test]
    fn a_frame_refuses_what_is_not_sent_every_tick() {
        let mut f = TickFrame {
            header: header(),
            bodies: tick().into_iter().map(|e| e.body).collect(),
        };
        assert_eq!(
            TickFrame::decode(&f.encode(), 42),
            Err(DecodeError::NotFramable("digest"))
        );
        f.bodies.pop();
        let bytes = f.encode();
        assert_eq!(TickFrame::decode(&bytes, 42), Ok(f.clone()));
        assert!(matches!(
            TickFrame::decode(&bytes, 43),
            Err(DecodeError::Mission { .. })
        ));
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(TickFrame::decode(&long, 42), Err(DecodeError::Trailing(1)));
        assert!(matches!(
            TickFrame::decode(&bytes[..bytes.len() - 1], 42),
            Err(DecodeError::Malformed(_))
        ));
        // A frame is not an envelope, nor the other way round.
        assert!(Envelope::decode(&bytes, 42).is_err());
    }
}
