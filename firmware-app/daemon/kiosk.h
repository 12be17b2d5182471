// faceboothd's kiosk screen: the routes behind the kiosk page (firmware-app/kiosk/index.html,
// installed as <data>/kiosk/index.html) that StatusServer serves beside GET /status.
//
// Contract:
// - Routes (all under /kiosk; nothing in a request ever names a file — the
//   page, thumbnails and the result are the daemon's own):
//     GET  /kiosk                 the page (text/html; 404 naming the file when it is not installed)
//     GET  /kiosk/state           JSON: {status: <the status document>, preview: {frames, face, hint,
//                                 camera_error}, targets: [{index, name, active}], disk: {free_bytes, low},
//                                 report: {take, result, quality, face_fraction} of the last done take | null,
//                                 privacy: {keep_takes_h, keep_results_h} (null: for ever),
//                                 share: {available}}
//     GET  /kiosk/preview.mjpg    multipart/x-mixed-replace JPEG stream (boundary "fbframe"), the
//                                 tracked face drawn on it; ≤ 8 streams at once, this and the
//                                 composite's together (more: 503)
//     GET  /kiosk/preview.jpg     the latest preview frame (503 before the first)
//     GET  /kiosk/composite.mjpg  the live composite preview (composite_preview.h) as the same kind of
//                                 stream: the camera's face in the active target; within the 8 (more: 503);
//                                 503 when the kiosk has no model (a test's kiosk)
//     GET  /kiosk/composite.jpg   its latest frame (503 before the first)
//     GET  /kiosk/thumb/<i>.jpg   thumbnail of targets.folders[i] (its first frame, 160 px wide)
//     GET  /kiosk/result.mp4      the last result video (status last_result; Range requests served)
//     POST /kiosk/press           the record button: one press, as the GPIO button's (202)
//     POST /kiosk/target?i=<i>    makes targets.folders[i] the active target for the next take (200)
//     POST /kiosk/delete?take=<id> "delete my video": the take shown (id = the stem of last_result;
//                                 anything else 404) is deleted — recorded at once (202
//                                 {"deleting": id}), carried out between takes, then the status's
//                                 last_deleted is id; from the 202 on its result is not served
//     POST /kiosk/share?take=<id>  with [share]: the link to the take shown (share.h), made or the
//                                 live one: 200 {url, expires_in_s, downloads_left}; 404 no such
//                                 take; 503 no link can be made (error says why)
//     GET  /kiosk/share.png?take=<id> the QR code of that link (PNG, 8 px a module); 404 none live
//   POSTs must carry the header "X-Facebooth: 1" (else 403): a page on
//   another origin cannot send it without a CORS preflight, which is never
//   answered, so a web page elsewhere cannot press the button. Before any
//   route, StatusServer refuses other Hosts (DNS rebinding), Origins and
//   cross-site fetches (status_server.h refuse_foreign_request).
// - The preview runs only while someone watches (a /kiosk request in the
//   last 5 s): then, while the daemon is idle, the kiosk's thread owns the
//   camera (start/next/stop; camera.h) and finds the face (HOG on the frame
//   scaled to ≤ 320 px on its short side, ≤ 5 a second, then the 68 landmarks); while recording, the
//   recorder hands it every frame (frame(); ≤ 20 a second are shown) and the
//   live tracker's face (tracked()). pause_camera() (before a take) returns once the kiosk has
//   stopped the camera; resume_camera() gives it back. A camera error while
//   idle is shown (preview.camera_error, "camera unplugged: …") and the
//   camera is tried again every 2 s.
// - The composite preview runs only while someone watches IT (a composite
//   request in the last 5 s), on its own thread at nice +5 (the recorder and
//   the tracker come first), from the live tracker's results — nothing is
//   tracked twice: while recording, the recorder's tracker hands it every
//   tracked frame (tracked_frame(); only the newest waiting one is composited,
//   older ones are dropped); while idle, the kiosk's thread tracks the camera
//   frames with an OnlineTracker (instead of the HOG search above; the hint
//   then comes from its landmarks; the tracker starts afresh when the camera
//   starts and after 2 s without a face, so each visitor gets an identity of
//   their own, and the composite a parse model of their colours). The
//   target frame is the take's (or the idle) frame index modulo the target's
//   kept frames; the target is loaded when the composite is first watched
//   and again when the active target changes, and let go after 60 s
//   unwatched. state: preview.composite = {available, frames, composited,
//   passed_through, target, error, ms: {align, colour, blend, parse, jpeg}
//   (means per composited frame)}, preview.tracked_frames (this take's
//   tracked states so far), preview.recorded_frames (frames offered).
// - Face hint: "none" (no face), "closer" (face narrower than 18 % of the
//   frame), "turn" (the nose more than 25 % of the eye distance off the eyes'
//   midline: not facing the camera), "ok".
// - disk.low: the output folder's file system has < 200 MB free.
// Thread safety: every member may be called from any thread; the routes run
// on the server's workers.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/camera.h"
#include "capture/trigger.h"
#include "firmware-app/daemon/config.h"
#include "pipeline/landmarks/landmarks.h"
#include "pipeline/model/model.h"
#include "pipeline/track/track.h"

namespace httplib {
struct Request;
struct Response;
}  // namespace httplib

namespace facebooth::daemon {

// The routes that stream (a reply without an end while watched).
bool kiosk_stream_path(const std::string& path);

// Face hint for the preview from 68 landmarks in a frame `width` wide (see above).
std::string face_hint(const Landmarks68* face, int width);

// A Trigger that is the configured one plus the page's presses (press()).
class KioskTrigger final : public Trigger {
 public:
  explicit KioskTrigger(std::unique_ptr<Trigger> inner);
  std::optional<TriggerEvent> wait(std::chrono::microseconds timeout) override;
  void stop() override;
  std::string description() const override { return inner_->description(); }
  void press();  // any thread

 private:
  std::unique_ptr<Trigger> inner_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<TriggerEvent> presses_;
  bool stopped_ = false;
};

class ShareLinks;  // share.h

// What the daemon does for the page beyond the routes above.
struct KioskHooks {
  // "Delete my video" for job `id` (retention.h request_deletion: recorded at
  // once, carried out between takes). Throws Error when it cannot be recorded.
  std::function<void(const std::string& id)> delete_take;
  ShareLinks* share = nullptr;  // the LAN listener's links (share.h); null: no links
};

class Kiosk {
 public:
  // `camera` and `trigger` must outlive the kiosk; `status_json` is the status document.
  Kiosk(const Config& cfg, Camera& camera, KioskTrigger& trigger, const LandmarkDetector& detector,
        std::function<std::string()> status_json, std::function<std::string()> last_result,
        const FaceModel* model = nullptr,  // null: no composite preview
        KioskHooks hooks = {});
  ~Kiosk();
  Kiosk(const Kiosk&) = delete;
  Kiosk& operator=(const Kiosk&) = delete;

  // true: a kiosk route, `res` is the reply.
  bool handle(const httplib::Request& req, httplib::Response& res);

  void pause_camera();   // the daemon's thread, before a take: the kiosk lets go of the camera
  void resume_camera();  // after the take's processing
  void frame(const cv::Mat& bgr);            // recording: every frame (cheap: the newest is kept)
  void tracked(const Landmarks68* face);     // recording: the tracker's face (null: none)
  // Recording, the tracker's thread: a tracked frame for the composite preview (cheap: the newest is kept).
  void tracked_frame(const Frame& frame, const FaceState& state, const Eigen::VectorXf& identity);
  void take_started();                       // recording: counts of tracked frames start again
  // A visitor's video was deleted: the preview and composite frames held in
  // memory and the cached report go too.
  void forget_visitor();
  std::string active_target() const;
  double take_length_s() const;              // of the active target (take.length_s if set)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace facebooth::daemon
