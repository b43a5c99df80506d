function msgs = vind_json_subscribe(endpoint, topic, n, timeout_s)
% VIND_JSON_SUBSCRIBE  Receive N messages of TOPIC from `vind bridge json`.
%
%   msgs = vind_json_subscribe('tcp://127.0.0.1:5560', 'ekf', 10, 5)
%
% Connects a ZeroMQ SUB socket to the bridge's PUB endpoint, subscribes to the byte prefix
% {"topic":"TOPIC", (the bridge writes "topic" first, compactly, so that prefix selects one
% topic exactly) and returns a cell array of the decoded frames (jsondecode): each has
% topic, type, publisher, seq, stamp_s, received_ns and message (every field of the Vind
% message; an estimate's message.pose.position.x, message.state, message.state_names ...).
% Stops after N messages or when TIMEOUT_S passes without one (an error then: a silent bridge
% is not "no data").
%
% GNU Octave: the zeromq package (Debian: octave-zeromq; `pkg load zeromq`).
% MATLAB: JeroMQ on the Java class path (javaaddpath('jeromq-0.5.3.jar')).
  if nargin < 4, timeout_s = 5; end
  prefix = sprintf('{"topic":"%s",', topic);
  msgs = {};
  if exist('OCTAVE_VERSION', 'builtin')
    pkg load zeromq
    sock = zmq_socket(ZMQ_SUB);
    cleanup = onCleanup(@() zmq_close(sock));
    zmq_setsockopt(sock, ZMQ_SUBSCRIBE, prefix);
    zmq_connect(sock, endpoint);
    while numel(msgs) < n
      if ~zmq_poll(sock, round(timeout_s * 1000))
        error('vind:timeout', 'vind_json_subscribe: %d of %d messages of %s within %g s', ...
              numel(msgs), n, topic, timeout_s);
      end
      % zmq_recv truncates to the length asked for: ask for far more than a frame holds
      frame = zmq_recv(sock, 16 * 1024 * 1024, 0);
      msgs{end + 1} = jsondecode(char(frame)); %#ok<AGROW>
    end
  else
    ctx = org.zeromq.ZContext();
    cleanup = onCleanup(@() ctx.close());
    sock = ctx.createSocket(org.zeromq.SocketType.SUB);
    sock.subscribe(uint8(prefix));
    sock.connect(endpoint);
    sock.setReceiveTimeOut(round(timeout_s * 1000));
    while numel(msgs) < n
      frame = sock.recv(0);
      if isempty(frame)
        error('vind:timeout', 'vind_json_subscribe: %d of %d messages of %s within %g s', ...
              numel(msgs), n, topic, timeout_s);
      end
      msgs{end + 1} = jsondecode(native2unicode(typecast(frame, 'uint8')', 'UTF-8')); %#ok<AGROW>
    end
  end
end
