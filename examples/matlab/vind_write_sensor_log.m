function vind_write_sensor_log(file, streams)
% VIND_WRITE_SENSOR_LOG  Write sensor data in the layout `vind replay` and `vind calibrate` read.
%
%   s.name = 'wheel#twist';  s.kind = 'Twist2D';
%   s.t_s = (0:0.1:10)';                       % stamps in seconds (N x 1)
%   s.values = [ones(101,1) zeros(101,2)];     % vx, vy, yaw_rate (N x 3)
%   s.covariance = diag([0.01 0.01 0.001]);    % one m x m for every row, or N x m x m
%   vind_write_sensor_log('log.mat', {s});
%
% Each stream becomes sensors.<field>, its field name made from s.name (characters MATLAB does
% not allow become '_'); `mask` (N x 1, bit i = component i used), `frame_id`, `source_id`,
% `stamps_ns` (int64, exact) may be given too; everything is in docs/interop-matlab.md. The
% file is MAT v5 (-v7), which scipy, and so Vind, reads: not -v7.3.
  sensors = struct();
  for k = 1:numel(streams)
    s = streams{k};
    if ~isfield(s, 'name') || ~isfield(s, 'kind') || ~isfield(s, 'values')
      error('vind:layout', 'stream %d: expected the fields name, kind and values', k);
    end
    if ~isfield(s, 't_s') && ~isfield(s, 'stamps_ns')
      error('vind:layout', 'stream %s: expected t_s (seconds) or stamps_ns (int64)', s.name);
    end
    key = regexprep(s.name, '[^A-Za-z0-9_]', '_');
    if ~isletter(key(1)), key = ['s_' key]; end
    sensors.(key) = s;
  end
  vind_format = 'vind-mat-1'; %#ok<NASGU>
  save(file, 'vind_format', 'sensors', '-v7');
end
