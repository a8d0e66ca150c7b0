//! The viewer as a person sees it: `swarmflow serve` with the page loaded
//! in headless Chromium (driven through the DevTools protocol), which must
//! draw the field and a swarm that moves when Play is clicked, and add an
//! agent where the field is clicked.
//!
//! Needs Chromium (`chromium`, or the path in `SWARMFLOW_CHROMIUM`).
//! Without it the test says so and passes, unless
//! `SWARMFLOW_BROWSER_TEST=required` (as `.ci/run` sets, after installing
//! Debian's `chromium`). With `SWARMFLOW_SCREENSHOTS=DIR` it keeps its
//! screenshots there.

use base64::Engine as _;
use serde_json::{Value, json};
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::{Message, WebSocket, stream::MaybeTlsStream};

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SWARMFLOW_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser", "google-chrome"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Kills the process when dropped.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A DevTools connection attached to one page.
struct Page {
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    session: String,
    id: u64,
}

impl Page {
    fn call_on(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        self.id += 1;
        let mut m = json!({"id": self.id, "method": method, "params": params});
        if let Some(s) = session {
            m["sessionId"] = json!(s);
        }
        self.ws.send(Message::Text(m.to_string().into())).unwrap();
        loop {
            if let Message::Text(t) = self.ws.read().unwrap() {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["id"] == self.id {
                    assert!(v.get("error").is_none(), "{method}: {v}");
                    return v["result"].clone();
                }
            }
        }
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        let s = self.session.clone();
        self.call_on(Some(&s), method, params)
    }

    fn eval(&mut self, expression: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expression, "returnByValue": true, "awaitPromise": true}),
        );
        assert!(r.get("exceptionDetails").is_none(), "{expression}: {r}");
        r["result"]["value"].clone()
    }

    /// Waits until `expression` is true (at most `secs`).
    fn wait_for(&mut self, expression: &str, secs: u64) {
        let start = Instant::now();
        while self.eval(expression) != json!(true) {
            assert!(
                start.elapsed() < Duration::from_secs(secs),
                "waited {secs} s for {expression}; page state: {}",
                self.eval("JSON.stringify({connected: swarmflow.connected, frames: swarmflow.frames, errors: swarmflow.errors, scene: !!swarmflow.scene, field: !!swarmflow.field})")
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// A click as a mouse makes it, at page coordinates.
    fn click(&mut self, x: f64, y: f64) {
        for kind in ["mouseMoved", "mousePressed", "mouseReleased"] {
            self.call(
                "Input.dispatchMouseEvent",
                json!({"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}),
            );
        }
    }

    fn screenshot(&mut self) -> Vec<u8> {
        let r = self.call("Page.captureScreenshot", json!({"format": "png"}));
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().unwrap())
            .unwrap()
    }
}

/// The drawn swarm: how many pixels of the agents' colour the canvas has,
/// and their mean x.
const SWARM_PIXELS: &str = r#"(() => {
  const c = document.getElementById('view');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0, sx = 0, streams = 0, bodies = 0;
  for (let i = 0; i < d.length; i += 4) {
    const r = d[i], g = d[i + 1], b = d[i + 2];
    if (Math.abs(r - 31) < 12 && Math.abs(g - 95) < 12 && Math.abs(b - 191) < 12) { n++; sx += (i / 4) % c.width; }
    if (Math.abs(r - 159) < 10 && Math.abs(g - 179) < 10 && Math.abs(b - 200) < 10) streams++;
    if (r === 75 && g === 85 && b === 99) bodies++;
  }
  return {n, x: n ? sx / n : 0, streams, bodies, width: c.width};
})()"#;

#[test]
fn the_page_draws_the_field_and_a_swarm_that_moves() {
    let Some(browser) = chromium() else {
        assert!(
            std::env::var("SWARMFLOW_BROWSER_TEST").as_deref() != Ok("required"),
            "SWARMFLOW_BROWSER_TEST=required but no Chromium was found (install Debian's `chromium`, or set SWARMFLOW_CHROMIUM)"
        );
        eprintln!("skipped: no Chromium (install Debian's `chromium` to run the browser test)");
        return;
    };
    let mut server = Command::new(env!("CARGO_BIN_EXE_swarmflow"))
        .args(["serve", "paper/fig10", "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(server.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let _server = Killed(server);
    let url = line.split_whitespace().find(|w| w.starts_with("http://")).unwrap().to_string();

    let profile = tempfile::tempdir().unwrap();
    let mut child = Command::new(&browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1280,800",
            "--remote-debugging-port=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg("about:blank")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", browser.display()));
    let stderr = child.stderr.take().unwrap();
    let _browser = Killed(child);
    // The DevTools address, from Chromium's standard error; the rest of
    // it is drained so that Chromium never blocks on a full pipe.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(u) = l.split_whitespace().find(|w| w.starts_with("ws://")) {
                let _ = tx.send(u.to_string());
            }
        }
    });
    let devtools = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("Chromium printed its DevTools address");
    let (ws, _) = tungstenite::connect(devtools).unwrap();
    let mut page = Page {
        ws,
        session: String::new(),
        id: 0,
    };
    let target = page.call_on(None, "Target.createTarget", json!({"url": url}));
    let attached = page.call_on(
        None,
        "Target.attachToTarget",
        json!({"targetId": target["targetId"], "flatten": true}),
    );
    page.session = attached["sessionId"].as_str().unwrap().to_string();
    page.call("Runtime.enable", json!({}));

    // The field and the swarm at its start.
    page.wait_for(
        "typeof swarmflow === 'object' && swarmflow.connected && !!swarmflow.field && swarmflow.draws > 0 && swarmflow.frames > 0",
        60,
    );
    // (One more animation frame: the last message drawn.)
    page.eval("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))");
    assert_eq!(
        page.eval("document.getElementById('title').textContent.startsWith('fig10')"),
        json!(true)
    );
    assert_eq!(page.eval("swarmflow.scene.agents"), json!(15));
    let start = page.eval(SWARM_PIXELS);
    assert!(start["n"].as_f64().unwrap() > 30.0, "the agents are drawn: {start}");
    assert!(start["streams"].as_f64().unwrap() > 500.0, "the streamlines are drawn: {start}");
    assert!(start["bodies"].as_f64().unwrap() > 500.0, "the bodies are drawn: {start}");
    let before = page.screenshot();

    // Play, clicked: the swarm moves downstream (to the right).
    let play = page.eval(
        "(() => { const r = document.getElementById('play').getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; })()",
    );
    page.click(play[0].as_f64().unwrap(), play[1].as_f64().unwrap());
    page.wait_for("swarmflow.frame.time > 0.4", 60);
    page.eval("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))");
    let later = page.eval(SWARM_PIXELS);
    assert!(later["n"].as_f64().unwrap() > 30.0, "{later}");
    assert!(
        later["x"].as_f64().unwrap() > start["x"].as_f64().unwrap() + 0.02 * start["width"].as_f64().unwrap(),
        "the drawn swarm moved right: {start} then {later}"
    );
    assert_eq!(page.eval("document.getElementById('play').textContent"), json!("Pause"));
    let after = page.screenshot();
    assert_ne!(before, after, "the screenshots differ over time");

    // A click on the field adds an agent there.
    let at = page.eval("(() => { const r = document.getElementById('view').getBoundingClientRect(); return [r.x + 0.08 * r.width, r.y + 0.5 * r.height]; })()");
    page.click(at[0].as_f64().unwrap(), at[1].as_f64().unwrap());
    page.wait_for("swarmflow.frame.n === 16", 30);
    assert_eq!(
        page.eval("swarmflow.errors.length"),
        json!(0),
        "{}",
        page.eval("JSON.stringify(swarmflow.errors)")
    );

    if let Some(dir) = std::env::var_os("SWARMFLOW_SCREENSHOTS") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("viewer-start.png"), &before).unwrap();
        std::fs::write(dir.join("viewer-playing.png"), &after).unwrap();
    }
}
