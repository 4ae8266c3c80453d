// The push channel, GET /api/stream (docs/api.md, "Push channel"): server-sent events,
// one "frame" event per published frame. EventSource reconnects by itself when the
// connection drops (the daemon restarts: it waits the server's "retry" of 1 s); when the
// browser gives up (an answer that is not a stream, e.g. 503 at the client limit) this
// opens a new one after a back-off.

export class LiveStream {
  // onFrame(frame), onOpen(), onState(text, good)
  constructor({ onFrame, onOpen, onState }) {
    this.onFrame = onFrame;
    this.onOpen = onOpen;
    this.onState = onState;
    this.source = null;
    this.backoffMs = 1000;
    this.frames = 0;
    this.lastPublished = null;
    this.rateFrames = 0;
    this.rateSince = performance.now();
    this.fps = 0;
    this.connect();
  }

  connect() {
    this.onState("connecting", false);
    const source = new EventSource("/api/stream");
    this.source = source;
    source.addEventListener("open", () => {
      this.backoffMs = 1000;
      this.onState("live", true);
      this.onOpen();
    });
    source.addEventListener("frame", (event) => {
      let frame;
      try {
        frame = JSON.parse(event.data);
      } catch {
        return;
      }
      ++this.frames;
      ++this.rateFrames;
      // the daemon's clock at publication: frames per second of it are the channel's
      // rate as delivered, whatever the page's own event loop lags
      if (typeof frame.t === "number") this.lastPublished = frame.t;
      const now = performance.now();
      if (now - this.rateSince >= 1000) {
        this.fps = (this.rateFrames * 1000) / (now - this.rateSince);
        this.rateFrames = 0;
        this.rateSince = now;
      }
      this.onFrame(frame);
    });
    source.addEventListener("wait", (event) => {
      try {
        this.onState("waiting: " + JSON.parse(event.data).message, false);
      } catch {
        this.onState("waiting", false);
      }
    });
    source.addEventListener("error", () => {
      if (source.readyState === EventSource.CLOSED) {
        this.onState(`reconnecting in ${Math.round(this.backoffMs / 1000)} s`, false);
        setTimeout(() => this.connect(), this.backoffMs);
        this.backoffMs = Math.min(this.backoffMs * 2, 10000);
      } else {
        this.onState("reconnecting", false);
      }
    });
  }
}
