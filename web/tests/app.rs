//! The whole app headless (egui without a window, eframe's test frame): it draws the body
//! views with a ghost per model, the stepper and the time controls, and a click on them does
//! what it says; what it publishes for the browser test (`window.rlsysidStatus`) says so.
#![cfg(feature = "app")]

use std::cell::RefCell;
use std::rc::Rc;

use eframe::egui::{self, Event, PointerButton, Pos2, RawInput, Rect};
use eframe::App as _;
use rlsysid_web::host::Host;
use rlsysid_web::inbox::Inbox;
use rlsysid_web::{Playground, PlaygroundApp, Settings};

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

/// A host that keeps the last status published.
#[derive(Clone, Default)]
struct Recorder(Rc<RefCell<String>>);

impl Host for Recorder {
    fn log(&self, _line: &str) {}
    fn publish_status(&self, status: &str, _first_plot: bool, _ready: bool) {
        *self.0.borrow_mut() = status.to_string();
    }
    fn read_dropped(&self, _f: egui::DroppedFileHandle, _n: String, _i: &Inbox, _c: &egui::Context) {}
}

struct Headless {
    app: PlaygroundApp,
    ctx: egui::Context,
    status: Recorder,
    frame: eframe::Frame,
}

impl Headless {
    fn new(state: Playground) -> Self {
        let status = Recorder::default();
        Headless {
            app: PlaygroundApp::from_state(state, Box::new(status.clone())),
            ctx: egui::Context::default(),
            status,
            frame: eframe::Frame::_new_kittest(),
        }
    }

    fn run(&mut self, events: Vec<Event>) -> serde_json::Value {
        let input = RawInput {
            screen_rect: Some(Rect::from_min_size(Pos2::ZERO, egui::vec2(1400.0, 900.0))),
            events,
            ..Default::default()
        };
        let (app, frame) = (&mut self.app, &mut self.frame);
        let mut out = self.ctx.run_ui(input, |ui| app.ui(ui, frame));
        out.textures_delta.clear();
        let _ = self.ctx.tessellate(out.shapes, out.pixels_per_point);
        serde_json::from_str(&self.status.0.borrow()).unwrap()
    }

    /// Moves to the centre of `rect` ([x0, y0, x1, y1]) and clicks there, over three frames.
    fn click(&mut self, rect: &serde_json::Value) -> serde_json::Value {
        let r: Vec<f32> = rect
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let at = Pos2::new((r[0] + r[2]) / 2.0, (r[1] + r[3]) / 2.0);
        self.run(vec![Event::PointerMoved(at)]);
        let button = |pressed| Event::PointerButton {
            pos: at,
            button: PointerButton::Primary,
            pressed,
            modifiers: Default::default(),
        };
        self.run(vec![button(true)]);
        self.run(vec![button(false)])
    }
}

fn loaded() -> Playground {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("model", MODEL).unwrap();
    p.run_scores_to_end();
    p
}

#[test]
fn it_draws_the_body_views_and_says_where_with_a_ghost_per_model() {
    let mut h = Headless::new(loaded());
    h.run(Vec::new());
    let s = h.run(Vec::new());
    assert_eq!(s["playback"]["row"], 0);
    assert_eq!(s["playback"]["playing"], false);
    assert!(s["playback"]["play_button"].is_array(), "{}", s["playback"]);
    assert!(s["playback"]["timeline"].is_array());
    assert!(s["playback"]["next_button"].is_array());
    assert!(s["episode"]["headline"].as_str().unwrap().starts_with("episode "));
    for pi in 0..2 {
        let p = &s["panels"][pi];
        let body = &p["body"];
        let r: Vec<f64> = body["rect"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!(
            r[2] - r[0] > 300.0 && r[3] - r[1] > 150.0,
            "panel {pi}: body view {r:?}"
        );
        assert_eq!(body["ghosts"], 1, "one ghost per model");
        assert_eq!(body["row"], 0);
        let plots: Vec<f64> = p["rect"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!(plots[1] >= r[3], "the plots are under the body view");
        let f = &p["file_scores"];
        assert_eq!(f["done"], true);
        assert_eq!(f["models"][0]["episodes_scored"], f["episodes"]);
        assert!(f["models"][0]["rmse"].as_f64().unwrap() > 0.0);
        assert!(
            p["runs"][0]["ghost_colour"][3].as_u64().unwrap() < 255,
            "a ghost is translucent"
        );
    }
}

#[test]
fn play_next_and_the_timeline_do_what_they_say() {
    let mut h = Headless::new(loaded());
    let s = h.run(Vec::new());
    let len = s["episode"]["len"].as_u64().unwrap();
    // the timeline: a click in its middle shows the middle row
    let s = h.click(&s["playback"]["timeline"]);
    let row = s["playback"]["row"].as_u64().unwrap();
    assert!(row > len / 4 && row < 3 * len / 4, "row {row} of {len}");
    assert_eq!(s["panels"][0]["body"]["row"], row, "the body view follows the time");
    // play: the time moves on while frames come
    let s = h.click(&s["playback"]["play_button"]);
    assert_eq!(s["playback"]["playing"], true);
    std::thread::sleep(std::time::Duration::from_millis(60));
    let s = h.run(Vec::new());
    assert_ne!(s["playback"]["row"].as_u64().unwrap(), row, "playing moves the time");
    // pause with the space bar
    let s = h.run(vec![Event::Key {
        key: egui::Key::Space,
        physical_key: None,
        pressed: true,
        repeat: false,
        modifiers: Default::default(),
    }]);
    assert_eq!(s["playback"]["playing"], false);
    // next: the next episode, from its first row
    let index = s["episode"]["index"].as_u64().unwrap();
    let count = s["episode"]["count"].as_u64().unwrap();
    let s = h.click(&s["playback"]["next_button"]);
    assert_eq!(s["episode"]["index"].as_u64().unwrap(), (index + 1) % count);
    assert_eq!(s["playback"]["row"], 0);
}

#[test]
fn the_plots_draw_every_band_and_follow_the_bands_toggle() {
    use rlsysid_core::{Ensemble, ForwardModel};
    let a = ForwardModel::from_bytes(MODEL).unwrap();
    let b = ForwardModel::init(a.meta.clone(), 7).unwrap();
    let ens = Ensemble::new(vec![a, b]).unwrap().to_bytes().unwrap();
    let mut p = loaded();
    p.load_bytes("ens", &ens).unwrap();
    p.run_scores_to_end();
    let mut h = Headless::new(p);
    h.run(Vec::new());
    let s = h.run(Vec::new());
    for pi in 0..2 {
        let p = &s["panels"][pi];
        let plots = p["plots"].as_u64().unwrap();
        assert!(plots > 0);
        assert_eq!(
            p["band_areas"].as_u64().unwrap(),
            2 * plots,
            "panel {pi}: two levels per plot"
        );
        assert_eq!(p["body"]["ghosts"], 2, "the model and the ensemble");
        assert_eq!(p["file_scores"]["models"].as_array().unwrap().len(), 2);
        let ens = p["file_scores"]["models"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["label"].as_str().unwrap().contains('×'))
            .unwrap();
        assert!(
            ens["coverage"][1].as_f64().is_some(),
            "the band's coverage over the file"
        );
    }
    // the toggle: the kept drawing of the plots is redrawn without the bands
    let s = h.click(&s["bands_toggle"]);
    assert_eq!(s["show_bands"], false);
    let s = h.run(Vec::new());
    assert_eq!(s["panels"][0]["band_areas"], 0);
    assert_eq!(s["panels"][1]["band_areas"], 0);
}
