function vind_mat_summary(file)
% VIND_MAT_SUMMARY  Print what a file of `vind export mat` holds.
%
%   vind_mat_summary('run.mat')
%
% One line per struct: sensors.<stream> (kind, samples, values), ranges.<name>, gnss.<topic>,
% filters.<filter> (estimates, state names). Works in MATLAB and GNU Octave (MAT v5 files).
  d = load(file);
  if ~isfield(d, 'vind_format') || ~strcmp(d.vind_format, 'vind-mat-1')
    error('vind:format', '%s: not a file of vind export mat (no vind_format ''vind-mat-1'')', file);
  end
  groups = {'sensors', 'ranges', 'gnss', 'filters'};
  for g = 1:numel(groups)
    if ~isfield(d, groups{g}), continue; end
    group = d.(groups{g});
    names = fieldnames(group);
    for k = 1:numel(names)
      s = group.(names{k});
      if isfield(s, 't_s'), t = s.t_s; else, t = double(s.stamps_ns) / 1e9; end
      n = numel(t);
      span = 0;
      if n > 1, span = t(end) - t(1); end
      if ~isfield(s, 'name'), s.name = names{k}; end
      switch groups{g}
        case 'sensors'
          extra = s.kind;
          if isfield(s, 'value_names')
            extra = sprintf('%s, values %s', s.kind, strjoin(s.value_names, ' '));
          end
        case 'ranges'
          extra = sprintf('%d beacons', numel(s.beacon_ids));
        case 'gnss'
          extra = 'lat lon alt';
        case 'filters'
          extra = sprintf('states %s', strjoin(s.state_names, ' '));
      end
      fprintf('%s.%s (%s): %d samples over %.1f s; %s\n', groups{g}, names{k}, s.name, n, ...
              span, extra);
    end
  end
end
