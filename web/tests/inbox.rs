//! Files read outside the frame: the inbox (filled by a reader's clone, emptied by the app)
//! and [`Playground::load_read`], the one place that words a failed read.

use rlsysid_web::inbox::Inbox;
use rlsysid_web::state::{Loaded, Playground, Settings};

const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

#[test]
fn a_failed_read_changes_nothing_but_the_message() {
    let mut p = Playground::new(Settings::default());
    assert_eq!(
        p.load_read("eps", Ok::<_, String>(EPISODES)).unwrap(),
        Loaded::Episodes(2)
    );
    let generation = p.generation;
    let e = p
        .load_read("gone.safetensors", Err::<&[u8], _>("No such file or directory"))
        .unwrap_err();
    assert_eq!(e, "could not read `gone.safetensors`: No such file or directory");
    let m = p.message.clone().unwrap();
    assert!(m.error && m.text == e);
    assert_eq!(p.generation, generation, "nothing recomputed");
    assert_eq!(p.episodes.as_ref().unwrap().source, "eps");
}

#[test]
fn the_inbox_delivers_what_its_clones_received_in_order() {
    let inbox = Inbox::default();
    let reader = inbox.clone();
    reader.push("episodes.safetensors".into(), Ok(EPISODES.to_vec()));
    reader.push("locked.safetensors".into(), Err("NotAllowedError".into()));
    let mut p = Playground::new(Settings::default());
    inbox.deliver_to(&mut p);
    assert_eq!(p.episodes.as_ref().unwrap().source, "episodes.safetensors");
    let m = p.message.clone().unwrap();
    assert!(
        m.error && m.text == "could not read `locked.safetensors`: NotAllowedError",
        "{m:?}"
    );
    assert!(inbox.take().is_empty() && reader.take().is_empty(), "delivered once");
}
